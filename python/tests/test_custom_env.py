"""depaint.train(env=factory): training on a Python environment (docs/python.md,
"Training on your own environment")."""
import numpy as np
import pytest

import depaint
from depaint.envs import cooperative_navigation_v0
from depaint.spaces import Box, Discrete
from test_train import policy_params, read_metrics

pytestmark = pytest.mark.skipif(not depaint._core.HAVE_TRAINER, reason="no library trainer in this build")


class LineEnv:
    """Two agents on a line, PettingZoo's parallel API. Actions: 0: left, 1:
    right, 2..4: stay. Reward -|x - target|; utility: the distance to the other
    agent; peak margin: box - |x|. Observation: [x, target - x, other - x, box - |x|]."""

    def __init__(self, horizon=20, box=1.5, step=0.1, break_contract=None, actions=5):
        self.possible_agents = ["robot_0", "robot_1"]
        self.agents = []
        self.horizon, self.box, self.dx = horizon, box, step
        self.targets = np.array([0.6, -0.6])
        self.break_contract = break_contract
        self._obs_space = Box(-np.inf, np.inf, (4,), np.float32)
        self._act_space = Box(-1, 1, (1,), np.float32) if break_contract == "box_actions" else \
            Discrete(actions, start=1 if break_contract == "start_one" else 0)
        self.actions_seen = set()

    def observation_space(self, agent):
        return self._obs_space

    def action_space(self, agent):
        if self.break_contract == "mixed_actions" and agent == "robot_1":
            return Discrete(4)
        return self._act_space

    def _obs(self):
        obs = {}
        for i, a in enumerate(self.possible_agents):
            x, other = self.x[i], self.x[1 - i]
            obs[a] = np.array([x, self.targets[i] - x, other - x, self.box - abs(x)], np.float32)
        if self.break_contract == "short_obs":
            obs["robot_1"] = obs["robot_1"][:3]
        return obs

    def reset(self, seed=None, options=None):
        if seed is not None or not hasattr(self, "rng"):
            self.rng = np.random.default_rng(seed)
        self.x = self.rng.uniform(-1, 1, 2)
        self.t = 0
        self.agents = list(self.possible_agents)
        infos = {a: {"average_threshold": 0.2, "peak_threshold": 0.0} for a in self.agents}
        if self.break_contract == "obs_only":
            return self._obs()
        if self.break_contract == "no_thresholds":
            infos = {a: {} for a in self.agents}
        return self._obs(), infos

    def step(self, actions):
        if self.break_contract == "raises" and self.t == 3:
            raise ZeroDivisionError("the environment broke")
        if sorted(actions) != sorted(self.agents):
            raise AssertionError(f"actions for {sorted(actions)}, live agents {self.agents}")
        for i, a in enumerate(self.possible_agents):
            if a in actions:
                act = actions[a]
                self.actions_seen.add(int(act))
                self.x[i] += self.dx * (-1 if act == 0 else 1 if act == 1 else 0)
        self.t += 1
        done = self.t >= self.horizon
        index = {a: i for i, a in enumerate(self.possible_agents)}
        rewards = {a: -abs(self.x[index[a]] - self.targets[index[a]]) for a in self.agents}
        infos = {a: {"utility": abs(self.x[0] - self.x[1]), "peak_margin": self.box - abs(self.x[index[a]])}
                 for a in self.agents}
        if self.break_contract == "no_utility":
            del infos["robot_1"]["utility"]
        obs = {a: o for a, o in self._obs().items() if a in self.agents}
        terms = {a: self.break_contract == "robot_0_leaves" and a == "robot_0" and self.t == 5 for a in self.agents}
        truncs = {a: done for a in self.agents}
        self.agents = [a for a in self.agents if not (terms[a] or truncs[a])]
        return obs, rewards, terms, truncs, infos


def test_depaint_learns_on_a_python_environment(tmp_path):
    """The team's objective return, mean of the last 20 iterations minus the
    first 20, in 150 iterations with eta1 = 1e-3. Measured on seeds 0..4
    (docs/performance.md): +7.4, +3.7, +6.5, +5.3, +5.5; with eta1 = eta1_init = 0
    (no learning) -1.6 to +1.0. Asserted: more than 2 on seeds 0 and 1."""
    gains = []
    for seed in (0, 1):
        result = depaint.train(env=LineEnv, out=tmp_path / f"s{seed}", seed=seed, iterations=150, batch=10,
                               eta1=1e-3, eval_episodes=10, plot=False)
        header, rows = read_metrics(result["metrics_path"])
        ret = np.array([float(r[header.index("objective_return")]) for r in rows])
        gains.append(ret[-20:].mean() - ret[:20].mean())
        team = depaint.load_policy(result["policy_path"])  # a saved team like any other
        assert team.num_agents == 2
    print("learning gains", gains)
    assert min(gains) > LEARNING_MARGIN, gains


LEARNING_MARGIN = 2.0


def test_the_built_in_task_through_the_protocol_is_the_built_in_task(tmp_path):
    sets = dict(iterations=4, batch=3, seed=7, plot=False)
    ours = depaint.train(env=lambda: cooperative_navigation_v0.parallel_env(), out=tmp_path / "py", **sets)
    built_in = depaint.train(out=tmp_path / "cpp", **sets)
    assert 'name = "python_env_' in (tmp_path / "py" / "config.toml").read_text()  # really the protocol
    assert read_metrics(ours["metrics_path"]) == read_metrics(built_in["metrics_path"])
    assert policy_params(ours["policy_path"]) == policy_params(built_in["policy_path"])
    for s in (ours["summary"], built_in["summary"]):
        s.pop("wall_seconds")
    assert ours["summary"] == built_in["summary"]


class LooseTypes(LineEnv):
    """LineEnv's numbers in other types the contract allows (numpy scalars, float64, lists, views
    that are not contiguous, 2-D arrays, numpy bools), each equal in value to LineEnv's, so that
    training reads the same numbers whichever reader takes them (the C fast reads or the
    Python checks). ``how`` picks which parts change."""

    def __init__(self, how, **kwargs):
        super().__init__(**kwargs)
        self.how = how

    def _loosen_obs(self, obs):
        out = {}
        for k, (a, o) in enumerate(obs.items()):
            if self.how == "obs":  # each agent's another way
                o = [o.tolist(), o.astype(np.float64), np.repeat(o, 2)[::2]][(k + self.t) % 3]
            elif self.how == "obs_2d":
                o = o.reshape(2, 2)
            out[a] = o
        return out

    def reset(self, seed=None, options=None):
        obs, infos = super().reset(seed, options)
        return self._loosen_obs(obs), infos

    def step(self, actions):
        obs, rew, term, trunc, infos = super().step(actions)
        if self.how == "numbers":
            rew = {a: np.longdouble(r) for a, r in rew.items()}  # not a Python float: the Python reader
            for info in infos.values():
                info["utility"] = np.float64(info["utility"])
            term = {a: np.bool_(v) for a, v in term.items()}
            trunc = {a: np.bool_(v) for a, v in trunc.items()}
        return self._loosen_obs(obs), rew, term, trunc, infos


class WithState(LineEnv):
    """LineEnv with a state() (both observations): a float32 array, or ``kind`` another type."""

    def __init__(self, kind="float32", **kwargs):
        super().__init__(**kwargs)
        self.kind = kind

    def state(self):
        s = np.concatenate([self._obs()[a] for a in self.possible_agents])
        return {"float32": s, "float64": s.astype(np.float64), "list": s.tolist(), "strided": np.repeat(s, 2)[::2]}[self.kind]


@pytest.mark.parametrize("variant", ["obs", "obs_2d", "numbers", "state_float32", "state_float64", "state_list",
                                     "state_strided"])
def test_every_reader_gives_the_same_numbers(tmp_path, variant, monkeypatch):
    from depaint import _custom_env
    sets = dict(iterations=3, batch=3, seed=4, plot=False)
    plain = depaint.train(env=LineEnv, out=tmp_path / "plain", **sets)
    if variant.startswith("state_"):
        factory = lambda: WithState(variant[len("state_"):])  # noqa: E731
    else:
        factory = lambda: LooseTypes(variant)  # noqa: E731
    python_reads = []  # which steps' results went to the Python reader (not the C fast reads)
    for name in ("_read_step", "_state_row"):
        def counted(self, b, *args, _name=name, _f=getattr(_custom_env.Streams, name)):
            if self.episodes.t < self.t:  # during a step, not a reset
                python_reads.append(_name)
            return _f(self, b, *args)
        monkeypatch.setattr(_custom_env.Streams, name, counted)
    other = depaint.train(env=factory, out=tmp_path / "other", **sets)
    assert read_metrics(other["metrics_path"]) == read_metrics(plain["metrics_path"])
    assert policy_params(other["policy_path"]) == policy_params(plain["policy_path"])
    python_reader = {"numbers": "_read_step", "obs": "_state_row", "state_list": "_state_row",
                     "state_strided": "_state_row"}.get(variant)
    assert set(python_reads) == ({python_reader} if python_reader else set()), variant


def test_cmix_through_the_protocol_is_cmix(tmp_path):
    sets = dict(algorithm="cmix", iterations=3, plot=False, seed=2)
    ours = depaint.train(env=lambda: cooperative_navigation_v0.parallel_env(agents=2), out=tmp_path / "a", **sets)
    built_in = depaint.train(out=tmp_path / "b", agents=2, **sets)
    assert read_metrics(ours["metrics_path"]) == read_metrics(built_in["metrics_path"])
    assert policy_params(ours["policy_path"]) == policy_params(built_in["policy_path"])
    line = depaint.train(env=LineEnv, out=tmp_path / "line", **sets)
    assert line["status"] == "completed"


@pytest.mark.parametrize("algorithm", ["depaint", "cmix"])
def test_any_number_of_discrete_actions(tmp_path, algorithm):
    """Discrete(3): the policies get 3 outputs, the environment sees only actions 0..2 (all of them), and
    the saved team loads with 3 actions, also where the task is not registered (the file's [env] actions)."""
    made = []

    def factory():
        made.append(LineEnv(actions=3))
        return made[-1]

    size = dict(batch=3) if algorithm == "depaint" else dict(episodes=3)
    result = depaint.train(env=factory, algorithm=algorithm, out=tmp_path / "run", iterations=4, seed=1, plot=False,
                           **size)
    assert result["status"] == "completed"
    seen = set().union(*(e.actions_seen for e in made))
    assert seen == {0, 1, 2}, seen
    assert "actions = 3" in (tmp_path / "run" / "config.toml").read_text()
    team = depaint.load_policy(result["policy_path"])
    assert team.num_actions == 3
    obs = np.zeros((5, 2, 8), np.float32)  # the global state (both observations), what every team reads
    probs = team.probabilities(obs)
    assert probs.shape == (5, 2, 3)
    np.testing.assert_allclose(probs.sum(axis=-1), 1.0, rtol=1e-5)
    assert set(np.unique(team.act(obs))) <= {0, 1, 2}
    # A process that never registered the environment reads the count from the file.
    import subprocess, sys
    code = ("import depaint, numpy as np; t = depaint.load_policy(%r); "
            "print(t.num_actions, t.probabilities(np.zeros((1, 2, 8), np.float32)).shape)") % str(result["policy_path"])
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out[0] == "3" and out[-1] == "3)", out


def test_thread_count_does_not_change_the_run(tmp_path):
    runs = [depaint.train(env=LineEnv, out=tmp_path / f"t{t}", threads=t, iterations=3, batch=4, plot=False)
            for t in (1, 2)]
    assert read_metrics(runs[0]["metrics_path"]) == read_metrics(runs[1]["metrics_path"])
    assert policy_params(runs[0]["policy_path"]) == policy_params(runs[1]["policy_path"])


def test_thresholds_from_arguments(tmp_path):
    with pytest.raises(depaint.ContractError, match="average_threshold"):
        depaint.train(env=lambda: LineEnv(break_contract="no_thresholds"), out=tmp_path / "a", iterations=1)
    r = depaint.train(env=lambda: LineEnv(break_contract="no_thresholds"), out=tmp_path / "b", iterations=1,
                      average_threshold={"robot_0": 0.5, "robot_1": 0.1}, peak_threshold=0.0, plot=False)
    assert r["status"] == "completed"


@pytest.mark.parametrize("broken, error, match", [
    ("no_utility", depaint.ContractError, "'utility'"),
    ("short_obs", depaint.ContractError, "3 numbers, expected 4"),
    ("box_actions", depaint.ContractError, "not discrete"),
    ("start_one", depaint.ContractError, "start 0"),
    ("mixed_actions", depaint.ContractError, "'robot_1' has 4 actions but that of 'robot_0' has 5"),
    ("obs_only", depaint.ContractError, "reset\\(\\) must return"),
    ("raises", ZeroDivisionError, "the environment broke"),
])
def test_broken_contracts_raise_clear_errors(tmp_path, broken, error, match):
    with pytest.raises(error, match=match):
        depaint.train(env=lambda: LineEnv(break_contract=broken), out=tmp_path / "run", iterations=2, batch=2,
                      plot=False)


def test_refused_settings(tmp_path):
    with pytest.raises(ValueError, match="checkpoint"):
        depaint.train(env=LineEnv, out=tmp_path / "a", checkpoint_every=1, iterations=2)
    with pytest.raises(ValueError, match="resume"):
        depaint.train(env=LineEnv, out=tmp_path / "a", resume=True)
    with pytest.raises(TypeError, match="callable"):
        depaint.train(env=LineEnv(), out=tmp_path / "a", iterations=2)
    with pytest.raises(ValueError, match="mpi"):
        depaint.train(env=LineEnv, out=tmp_path / "a", backend="mpi", iterations=2)
    with pytest.raises(depaint.ConfigError, match="agents"):
        depaint.train(env=LineEnv, out=tmp_path / "a", agents=3, iterations=2)


def test_a_team_trained_on_a_python_environment_loads_anywhere(tmp_path):
    import subprocess
    import sys
    r = depaint.train(env=LineEnv, out=tmp_path / "run", iterations=2, batch=2, plot=False)
    here = depaint.load_policy(r["policy_path"])
    assert here.agents == ["robot_0", "robot_1"] and here.state_dim == 8
    # Another process has no such task registered: the file's sizes still make the team.
    code = ("import depaint, numpy as np; t = depaint.load_policy(%r); "
            "print(t.num_agents, t.state_dim, t.agents, t.act(np.ones((2, 8), np.float32), greedy=True).tolist())"
            % r["policy_path"])
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.startswith("2 8 ['agent_0', 'agent_1']"), out
    assert out.strip().endswith(str(here.act(np.ones((2, 8), np.float32), greedy=True).tolist())), out


def test_environment_exceptions_keep_their_traceback(tmp_path):
    with pytest.raises(ZeroDivisionError) as info:
        depaint.train(env=lambda: LineEnv(break_contract="raises"), out=tmp_path / "run", iterations=2, batch=2,
                      plot=False)
    assert any(entry.name == "step" and "test_custom_env" in str(entry.path) for entry in info.traceback)


def test_stream_seed_is_the_built_in_tasks_derivation():
    """reset(seed=stream_seed(s, k, b)) of a built-in parallel_env starts the
    episode the built-in task's copy b of stream k starts with: the batched
    API's copy b after reset(seed) draws from stream (seed, 0, b), so stream 0
    can be checked against it."""
    batch = cooperative_navigation_v0.batched_env(num_envs=3)
    obs, _ = batch.reset(seed=11)
    for b in range(3):
        env = cooperative_navigation_v0.parallel_env()
        single, _ = env.reset(seed=depaint.stream_seed(11, 0, b))
        assert (single["agent_0"] == obs[b, 0]).all()
    assert depaint.stream_seed(11, 0, 1) != depaint.stream_seed(11, 1, 0)


def test_episodes_end_with_the_environment_or_at_the_horizon(tmp_path):
    def steps(**env_kwargs):
        r = depaint.train(env=lambda: LineEnv(**env_kwargs), out=tmp_path / str(len(list(tmp_path.iterdir()))),
                          iterations=1, batch=2, horizon=20, plot=False)
        header, rows = read_metrics(r["metrics_path"])
        return [float(row[header.index("env_steps")]) for row in rows]
    full, short, longer = steps(), steps(horizon=8), steps(horizon=50)
    assert short[-1] * 20 == full[-1] * 8  # every episode ended after 8 steps
    assert longer == full                  # cut at the config's horizon
    # An agent done before the others gets no more actions (LineEnv asserts it); the run goes on.
    assert steps(break_contract="robot_0_leaves") == full


def test_a_layout_that_does_not_fit_the_state_is_refused_naming_the_agent(tmp_path):
    class Shifted(LineEnv):
        observation_layout = [(0, 4), (6, 4)]  # robot_1's slice runs past the 8-number state

    with pytest.raises(ValueError, match=r"agent 'robot_1''s observation \(4 numbers at offset 6\) does not fit "
                                         r"the 8-number state"):
        depaint.train(env=Shifted, out=tmp_path / "a", algorithm="cmix", iterations=1, plot=False)
    with pytest.raises(ValueError, match="robot_1"):  # declared wrong: refused whatever the learner
        depaint.train(env=Shifted, out=tmp_path / "b", iterations=1, plot=False)
