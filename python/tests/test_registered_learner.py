"""A learner that no file of the package names: the toy random search of
tests/random_search_learner.cpp, compiled into the test-only module
_depaint_toy_learner (beside the package in the build tree, never installed),
is registered into depaint._core through its registration hook, then trained
with depaint.train and loaded with depaint.load_policy like any other."""
import os

import numpy as np
import pytest

import depaint


@pytest.fixture(scope="module")
def random_search():
    try:
        import _depaint_toy_learner
    except ImportError:
        if os.environ.get("DEPAINT_SOURCE_DIR"):  # under ctest the build made it: missing is a failure
            raise
        pytest.skip("_depaint_toy_learner is built with the tests (build/python)")
    try:
        depaint._core.learner_facts("random_search")
    except ValueError:  # not registered yet in this process
        _depaint_toy_learner.register()
    return depaint._core.learner_facts("random_search")


def test_a_learner_registered_from_outside_trains_and_loads(tmp_path, random_search):
    assert random_search["label"] == "random search"
    assert not random_search["needs_communicator"]
    r = depaint.train(algorithm="random_search", step_size=0.2, iterations=3, horizon=6, eval_episodes=4, seed=3,
                      out=tmp_path / "run", plot=False)
    assert r["status"] == "completed", r["message"]
    assert r["iterations_done"] == 3
    assert "\n[random_search]\ncandidates = 3" in (tmp_path / "run" / "config.toml").read_text()
    with pytest.raises(depaint.ConfigError, match="random_search"):  # its own range, named
        depaint.train(algorithm="random_search", step_size=0, out=tmp_path / "bad", plot=False)

    team = depaint.load_policy(r["policy_path"])
    assert team.algorithm == "random_search"
    assert team.layer_sizes == [12, 5] and team.num_agents == 3
    # Its own team policy decides: member j's softmax of its linear layer on the state.
    state = np.random.default_rng(1).normal(0, 0.5, 12).astype(np.float32)
    p = team.probabilities(np.tile(state, (3, 1)))
    for j, m in enumerate(team.members):
        logits = m.forward(state[None])[0].astype(np.float64)
        want = np.exp(logits - logits.max())
        np.testing.assert_allclose(p[j], want / want.sum(), rtol=1e-5, atol=1e-7)
    # A learner without a sampling key acts greedily: its most probable action.
    assert team.act(np.tile(state, (3, 1))).tolist() == np.argmax(p, axis=-1).tolist()
