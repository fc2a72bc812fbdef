"""Shared helpers of the depaint package's tests (run by ctest: python_pytest)."""
import json
import os
import struct
import subprocess

import numpy as np
import pytest

import depaint


def write_policy(path, config_toml, layer_sizes, num_agents, seed=0):
    """A policy.bin written by hand from docs/formats.md (an independent check of
    the layout): random parameters, copy i of agent i differing per agent."""
    p = sum(a * b + b for a, b in zip(layer_sizes[:-1], layer_sizes[1:]))
    rng = np.random.default_rng(seed)
    thetas = [rng.normal(0, 0.5, num_agents * p).astype("<f4") for _ in range(num_agents)]
    header = {"num_agents": num_agents, "layer_sizes": layer_sizes, "params_per_member": p,
              "params_per_agent": num_agents * p, "dtype": "float32", "config": config_toml}
    with open(path, "wb") as f:
        f.write(b"DEPAINT-POLICY 1\n")
        f.write(json.dumps(header).encode() + b"\n")
        for t in thetas:
            f.write(t.tobytes())
    return thetas


@pytest.fixture
def coop_policy(tmp_path):
    toml = depaint.resolve_config(agents=3)
    path = tmp_path / "policy.bin"
    thetas = write_policy(path, toml, depaint._core.policy_layer_sizes(12), 3)
    return path, thetas


def depaint_bin():
    path = os.environ.get("DEPAINT_BIN", "")
    return path if path and os.path.exists(path) else None


def run_cli(*args):
    exe = depaint_bin()
    if exe is None:
        pytest.skip("the depaint binary is not built (DEPAINT_BIN)")
    return subprocess.run([exe, *map(str, args)], capture_output=True, text=True, check=True)


def random_actions(rng, env):
    return {a: int(rng.integers(5)) for a in env.agents}


def unpack_floats(data):
    return struct.unpack(f"<{len(data) // 4}f", data)
