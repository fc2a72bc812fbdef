"""docs/formats.md's numpy reader of policy.bin, run against a policy the trainer saved:
its weights and action probabilities must equal the package's own (C++) ones."""
import os
import re
from pathlib import Path

import numpy as np

import depaint

DOC = Path(os.environ.get("DEPAINT_SOURCE_DIR", Path(__file__).resolve().parents[2])) / "docs" / "formats.md"


def test_the_documented_numpy_reader_reads_a_saved_policy(tmp_path):
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(), re.S)
    assert len(blocks) == 1
    scope = {}
    exec(compile(blocks[0], "docs/formats.md", "exec"), scope)
    result = depaint.train(out=str(tmp_path / "run"), iterations=3, batch=2, horizon=4, eval_episodes=1, plot=False)
    header, member = scope["read_policy"](result["policy_path"])
    team = depaint.load_policy(result["policy_path"])
    assert header["num_agents"] == 3
    env = depaint.envs.cooperative_navigation_v0.parallel_env(agents=3, horizon=4)
    observations, _ = env.reset(seed=5)
    probabilities = team.probabilities(observations)
    for j, agent in enumerate(env.possible_agents):
        layers = member(j, j)
        torch_layout = team.members[j]
        for (w, b), w_pkg, b_pkg in zip(layers, torch_layout.weights, torch_layout.biases):
            np.testing.assert_array_equal(w, w_pkg)
            np.testing.assert_array_equal(b, b_pkg)
        ours = scope["action_probabilities"](layers, observations[agent])
        np.testing.assert_allclose(ours, probabilities[agent], rtol=1e-5, atol=1e-6)
