"""The batched numpy API: B copies, arrays [B, n, ...], the same episodes as the parallel API."""
import numpy as np
import pytest

from depaint.envs import cooperative_navigation_v0, predator_prey_v0


def test_shapes_and_dtypes():
    env = cooperative_navigation_v0.batched_env(num_envs=6, agents=4, horizon=5)
    obs, infos = env.reset(seed=3)
    assert obs.shape == (6, 4, 16) and obs.dtype == np.float32
    assert infos["average_threshold"].shape == (4,)
    obs, rew, term, trunc, info = env.step(np.zeros((6, 4), dtype=np.int32))
    assert obs.shape == (6, 4, 16) and rew.shape == (6, 4) and rew.dtype == np.float64
    assert term.shape == trunc.shape == (6, 4) and term.dtype == np.bool_
    for k in ("utility", "peak_margin", "cost", "at_goal"):
        assert info[k].shape == (6, 4)
    assert info["alive"].shape == info["capture_count"].shape == (6,)
    assert env.state().shape == (6, 16)
    for i in range(4):  # every agent observes its copy's global state
        np.testing.assert_array_equal(obs[:, i], env.state())


def test_copy_zero_is_the_parallel_episode():
    par = predator_prey_v0.parallel_env(predators=2, prey=1, horizon=12)
    bat = predator_prey_v0.batched_env(num_envs=5, predators=2, prey=1, horizon=12)
    pobs, _ = par.reset(seed=9)
    bobs, _ = bat.reset(seed=9)
    np.testing.assert_array_equal(bobs[0, 0], pobs["predator_0"])
    assert not np.array_equal(bobs[1, 0], bobs[0, 0])  # copies differ
    rng = np.random.default_rng(0)
    while par.agents:
        a = rng.integers(0, 5, size=(5, 3))
        pobs, prew, pterm, ptrunc, pinfo = par.step({ag: int(a[0, i]) for i, ag in enumerate(par.possible_agents)})
        bobs, brew, bterm, btrunc, binfo = bat.step(a)
        for i, ag in enumerate(par.possible_agents):
            np.testing.assert_array_equal(bobs[0, i], pobs[ag])
            assert brew[0, i] == prew[ag]
            assert binfo["utility"][0, i] == pinfo[ag]["utility"]
            assert binfo["peak_margin"][0, i] == pinfo[ag]["peak_margin"]
            assert btrunc[0, i] == ptrunc[ag] and bterm[0, i] == pterm[ag]
    assert bat.t == 12 and btrunc.all()


def test_episode_end_masks_and_reset():
    env = cooperative_navigation_v0.batched_env(num_envs=3, horizon=3)
    env.reset(seed=0)
    for t in range(3):
        _, rew, term, trunc, info = env.step(np.full((3, 3), 4))
        assert info["alive"].all()
    assert trunc.all() and not term.any()
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.full((3, 3), 4))
    env.reset()
    env.step(np.full((3, 3), 4))


def test_bad_actions():
    env = cooperative_navigation_v0.batched_env(num_envs=2)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros((2, 3), dtype=int))
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(2, 3\)"):
        env.step(np.zeros((3, 2), dtype=int))
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(6, dtype=int))
    with pytest.raises(TypeError, match="integers"):
        env.step(np.zeros((2, 3)))
    with pytest.raises(TypeError, match="integers"):
        env.step([["a", "b", "c"], ["a", "b", "c"]])
    with pytest.raises(ValueError, match="agent 2 in copy 1 is out of range"):
        env.step(np.array([[0, 1, 2], [0, 1, -1]]))
    env.step([[0, 1, 2], [3, 4, 0]])  # lists of ints are fine
    with pytest.raises(ValueError, match="num_envs"):
        cooperative_navigation_v0.batched_env(num_envs=0)


def test_observations_are_read_only_views_of_one_state_copy():
    env = cooperative_navigation_v0.batched_env(num_envs=2)
    obs, _ = env.reset(seed=0)
    assert obs.strides[1] == 0 and not obs.flags.writeable
    with pytest.raises(ValueError, match="read-only"):
        obs[0, 0, 0] = 1.0
    mine = obs.copy()
    mine[0, 0, 0] = 1.0  # a copy is the user's
