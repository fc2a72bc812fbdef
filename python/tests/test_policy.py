"""load_policy: numpy weights in PyTorch's layout, decentralized act / probabilities."""
import json

import numpy as np
import pytest

import depaint
from depaint.envs import cooperative_navigation_v0
from conftest import run_cli, write_policy


def test_weights_in_pytorch_layout(coop_policy):
    path, thetas = coop_policy
    team = depaint.load_policy(path)
    assert team.algorithm == "depaint" and team.num_agents == 3
    assert team.layer_sizes == [12, 128, 64, 5]
    assert team.agents == ["agent_0", "agent_1", "agent_2"]
    p = team.params_per_member
    for j, m in enumerate(team.members):
        np.testing.assert_array_equal(m.params, thetas[j][j * p:(j + 1) * p])  # block j of copy j
        assert [w.shape for w in m.weights] == [(128, 12), (64, 128), (5, 64)]
        assert [b.shape for b in m.biases] == [(128,), (64,), (5,)]
        assert m.activations == ["relu", "relu", "log_softmax"]
        # stored column-major (out x in): W[o, i] is element o + i * out
        assert m.weights[0][7, 3] == m.params[7 + 3 * 128]
        assert m.biases[0][5] == m.params[128 * 12 + 5]
        assert list(m.state_dict()) == ["0.weight", "0.bias", "2.weight", "2.bias", "4.weight", "4.bias"]


def test_probabilities_match_the_layout(coop_policy):
    team = depaint.load_policy(coop_policy[0])
    env = cooperative_navigation_v0.parallel_env()
    obs, _ = env.reset(seed=1)
    probs = team.probabilities(obs)
    for j, a in enumerate(env.possible_agents):
        logits = team.members[j].forward(obs[a][None])[0]
        ref = np.exp(logits - logits.max())
        np.testing.assert_allclose(probs[a], ref / ref.sum(), rtol=1e-4, atol=1e-6)
        assert probs[a].sum() == pytest.approx(1.0)


def test_act_on_every_observation_form(coop_policy):
    team = depaint.load_policy(coop_policy[0])
    par = cooperative_navigation_v0.parallel_env()
    obs, _ = par.reset(seed=2)
    a = team.act(obs, seed=0)
    assert set(a) == set(par.agents) and all(isinstance(v, int) and 0 <= v < 5 for v in a.values())
    assert a == team.act(obs, seed=0)  # a seed fixes the draws
    greedy = team.act(obs, greedy=True)
    probs = team.probabilities(obs)
    assert greedy == {k: int(np.argmax(v)) for k, v in probs.items()}
    stacked = np.stack([obs[k] for k in par.possible_agents])
    assert list(team.act(stacked, greedy=True)) == [greedy[k] for k in par.possible_agents]
    bat = cooperative_navigation_v0.batched_env(num_envs=4)
    bobs, _ = bat.reset(seed=2)
    ba = team.act(bobs, seed=1)
    assert ba.shape == (4, 3) and ba.dtype == np.int64
    bat.step(ba)
    assert team.probabilities(bobs).shape == (4, 3, 5)
    # a whole episode through the parallel API
    while par.agents:
        obs, *_ = par.step(team.act(obs))


def test_sampling_follows_the_probabilities(coop_policy):
    team = depaint.load_policy(coop_policy[0])
    bat = cooperative_navigation_v0.batched_env(num_envs=1)
    obs, _ = bat.reset(seed=0)
    many = np.repeat(obs, 20000, axis=0)
    acts = team.act(many, seed=3)
    freq = np.stack([(acts[:, j, None] == np.arange(5)).mean(0) for j in range(3)])
    np.testing.assert_allclose(freq, team.probabilities(obs)[0], atol=0.02)


def test_bad_observations_and_files(coop_policy, tmp_path):
    team = depaint.load_policy(coop_policy[0])
    with pytest.raises(KeyError, match="nobody"):
        team.act({"nobody": np.zeros(12)})
    with pytest.raises(ValueError, match="12"):
        team.act(np.zeros((3, 7)))
    with pytest.raises(ValueError, match="agents"):
        team.act(np.zeros((2, 12)))
    with pytest.raises(ValueError, match="shape"):
        team.act(np.zeros(12))
    with pytest.raises(Exception, match="missing.bin"):
        depaint.load_policy(tmp_path / "missing.bin")
    bad = tmp_path / "bad.bin"
    bad.write_bytes(b"NOT A POLICY\n")
    with pytest.raises(Exception, match="bad.bin"):
        depaint.load_policy(bad)
    short = tmp_path / "short.bin"
    short.write_bytes(coop_policy[0].read_bytes()[:-8])
    with pytest.raises(Exception, match="short.bin"):
        depaint.load_policy(short)


def test_cmix_team_acts_greedily_on_own_observation(tmp_path):
    toml = depaint.resolve_config(agents=3, algorithm="cmix")
    ref = {r["key"]: r["default"] for r in depaint.config_reference()}
    hidden = int(ref["cmix.hidden"])
    # K = 1 + n per-agent components (cmix.constraints = per_agent)
    sizes = [4, hidden, (1 + 3) * 5]
    write_policy(tmp_path / "cmix.bin", toml, sizes, 3)
    team = depaint.load_policy(tmp_path / "cmix.bin")
    assert team.algorithm == "cmix" and team.components == 4
    assert team.members[0].activations == ["relu", "linear"]
    env = cooperative_navigation_v0.parallel_env()
    obs, _ = env.reset(seed=0)
    acts = team.act(obs)
    for j, a in enumerate(env.possible_agents):
        q = team.members[j].forward(depaint.local_observation(obs[a], j)[None])[0].reshape(4, 5)
        assert acts[a] == int(np.argmax(q.min(axis=0)))
        assert team.probabilities(obs)[a][acts[a]] == 1.0
    own = np.stack([depaint.local_observation(obs[a], j) for j, a in enumerate(env.possible_agents)])
    assert list(team.act(own)) == [acts[a] for a in env.possible_agents]


def test_a_trained_team_from_the_cli(tmp_path):
    out = tmp_path / "run"
    run_cli("train", "--out", out, "--set", "iterations=3", "--set", "batch=2", "--quiet")
    team = depaint.load_policy(out / "policy.bin")
    env = cooperative_navigation_v0.parallel_env()
    obs, _ = env.reset(seed=0)
    assert set(team.act(obs)) == set(env.agents)
    # the saved config is the run's
    assert "iterations = 3" in team.config_toml


def test_probabilities_are_the_cpp_rollouts(tmp_path):
    # `depaint rollout` records pi(a | s) of every step as the C++ evaluation computes
    # it (member j from block j of copy j): the team must give the same numbers.
    out = tmp_path / "run"
    run_cli("train", "--out", out, "--set", "iterations=2", "--set", "batch=2", "--quiet")
    run_cli("rollout", "--policy", out / "policy.bin", "--seed", 1, "--episodes", 1, "--out", tmp_path / "r.jsonl")
    lines = [json.loads(x) for x in (tmp_path / "r.jsonl").read_text().splitlines()]
    episode = next(x for x in lines if x["kind"] == "episode")
    steps = [x for x in lines if x["kind"] == "step"]
    team = depaint.load_policy(out / "policy.bin")
    states = [episode] + steps
    for state, step in zip(states, steps):  # prob of step t is taken in the state before it
        obs = np.concatenate([np.r_[p, np.subtract(l, p)] for p, l in zip(state["pos"], state["landmarks"])])
        probs = team.probabilities(np.tile(obs.astype(np.float32), (3, 1)))
        np.testing.assert_allclose(probs, np.array(step["prob"]), rtol=1e-5, atol=1e-7)


def test_a_cmix_team_from_the_cli(tmp_path):
    out = tmp_path / "cmix"
    run_cli("train", "--out", out, "--set", "algorithm=cmix", "--set", "iterations=2", "--set", "episodes=2",
            "--quiet")
    team = depaint.load_policy(out / "policy.bin")
    assert team.algorithm == "cmix" and team.layer_sizes == [4, 64, 20] and team.components == 4
    env = cooperative_navigation_v0.parallel_env()
    obs, _ = env.reset(seed=0)
    while env.agents:
        obs, *_ = env.step(team.act(obs))


def test_a_python_environment_team_loads_where_its_task_is_unknown(tmp_path):
    """A file naming a Python environment's task that this process never registered gets the
    learner's own team policy from the layout its [env] section saved; a file written before the
    layout keys (only [env] actions) gets the layout from its networks, as it was read then."""
    import subprocess
    import sys
    algorithm, layer_sizes = "depaint", [8, 128, 64, 3]  # CMIX's files: test_custom_env's subprocess loads
    env = ('[env]\nname = "python_env_7"\nagents = 2\nstate_dim = 8\nactions = 3\n'
           'observation_layout = "0:4,4:4"\n')
    legacy = '[env]\nname = "python_env_7"\nactions = 3\n'
    states = np.random.default_rng(2).normal(0, 1, (5, 2, 8)).astype(np.float32)
    np.save(tmp_path / "states.npy", states)
    code = ("import depaint, numpy as np, sys; t = depaint.load_policy(sys.argv[1]); "
            "np.save(sys.argv[2], t.probabilities(np.load(sys.argv[3])))")
    got = {}
    for name, section in (("new", env), ("legacy", legacy)):
        path = tmp_path / f"{name}.bin"
        write_policy(path, f'algorithm = "{algorithm}"\n' + section, layer_sizes, 2, seed=4)
        subprocess.run([sys.executable, "-c", code, str(path), str(tmp_path / f"{name}.npy"),
                        str(tmp_path / "states.npy")], check=True, capture_output=True, text=True)
        got[name] = np.load(tmp_path / f"{name}.npy")
    assert got["new"].shape == (5, 2, 3)
    np.testing.assert_array_equal(got["new"], got["legacy"])
    np.testing.assert_allclose(got["new"].sum(axis=-1), 1.0, rtol=1e-6)
    # A layout that does not fit the networks is refused naming the file.
    bad = tmp_path / "bad.bin"
    write_policy(bad, f'algorithm = "{algorithm}"\n' + env.replace("actions = 3", "actions = 7"), layer_sizes, 2)
    r = subprocess.run([sys.executable, "-c", code, str(bad), str(tmp_path / "x.npy"), str(tmp_path / "states.npy")],
                       capture_output=True, text=True)
    assert r.returncode != 0 and "bad.bin" in r.stderr and "actions" in r.stderr, r.stderr
