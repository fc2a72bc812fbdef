"""Your own environment in depaint.train(env=factory): the protocol.

``factory()`` must return a fresh environment with PettingZoo's parallel API
(docs/python.md, "Training on your own environment", states the contract).
``describe(factory, ...)`` builds one copy to learn the team's shape; the C++
task of python/py_task.cpp then builds one ``Streams`` per agent-environment
stream (the trainer gives each agent its own B copies) and steps it.
"""
import re

import numpy as np

from . import _core


_MISSING = object()  # a key that is not there


class ContractError(ValueError):
    """The environment does not follow the contract of depaint.train(env=...)."""


def _agent_type(name):
    return re.sub(r"_\d+$", "", str(name))


def _check_reset(result, where):
    if not (isinstance(result, tuple) and len(result) == 2 and isinstance(result[0], dict)
            and isinstance(result[1], dict)):
        raise ContractError(f"{where}: reset() must return (observations, infos), two dicts keyed by agent, "
                            f"got {type(result).__name__}")
    return result


def _flat_obs(obs, agent, size, where):
    try:
        a = np.asarray(obs, dtype=np.float32).reshape(-1)
    except (TypeError, ValueError) as e:
        raise ContractError(f"{where}: the observation of {agent!r} is not numeric: {e}") from None
    if size is not None and a.size != size:
        raise ContractError(f"{where}: the observation of {agent!r} has {a.size} numbers, expected {size} "
                            f"(its observation_space's shape)")
    return a


def _number(infos, agent, key, where):
    info = infos.get(agent)
    if not isinstance(info, dict) or key not in info:
        raise ContractError(f"{where}: infos[{agent!r}] has no {key!r} (every live agent's infos after each step "
                            f"must hold 'utility' and 'peak_margin')")
    return _number_value(info[key], f"infos[{agent!r}][{key!r}]", where, key)


class Spec:
    """The team as one copy of the environment shows it."""

    def __init__(self, factory, horizon, average_threshold=None, peak_threshold=None):
        if not callable(factory):
            raise TypeError(f"env must be a callable that returns a new environment, got {type(factory).__name__}")
        self.factory = factory
        self.horizon = int(horizon)
        env = factory()
        where = type(env).__name__
        agents = getattr(env, "possible_agents", None)
        if not agents:
            raise ContractError(f"{where}: the environment needs a non-empty possible_agents list")
        self.agents = list(agents)
        check_unique_agents(self.agents, where)
        self.where = where
        self.obs_sizes = []
        self.num_actions = None  # every agent's: one count, each agent's policy has that many outputs
        for a in self.agents:
            act = env.action_space(a)
            n = getattr(act, "n", None)
            if n is None or getattr(act, "shape", ()) not in ((), None):
                raise ContractError(f"{where}: the action space of {a!r} is not discrete ({act!r}); "
                                    f"depaint.train needs Discrete(k), actions 0..k-1")
            if int(getattr(act, "start", 0)) != 0 or int(n) < 1:
                raise ContractError(f"{where}: the action space of {a!r} is {act!r}; depaint.train needs "
                                    f"Discrete(k) with actions 0..k-1 (start 0, k >= 1)")
            if self.num_actions is None:
                self.num_actions = int(n)
            elif int(n) != self.num_actions:
                raise ContractError(f"{where}: the action space of {a!r} has {int(n)} actions but that of "
                                    f"{self.agents[0]!r} has {self.num_actions}; every agent needs the same count")
            shape = getattr(env.observation_space(a), "shape", None)
            if shape is None:
                raise ContractError(f"{where}: the observation space of {a!r} has no shape (a Box is expected)")
            self.obs_sizes.append(int(np.prod(shape)))
        observations, infos = _check_reset(env.reset(seed=0), where)
        self.has_state = callable(getattr(env, "state", None))
        if self.has_state:
            try:
                state = np.asarray(env.state(), dtype=np.float32).reshape(-1)
            except NotImplementedError:
                self.has_state = False
        if not self.has_state:
            missing = [a for a in self.agents if a not in observations]
            if missing:
                raise ContractError(f"{where}: reset() returned no observation for {missing}")
            state = np.concatenate([_flat_obs(observations[a], a, s, where + ".reset()")
                                    for a, s in zip(self.agents, self.obs_sizes)])
        self.state_dim = int(state.size)
        self.observation_layout = getattr(env, "observation_layout", None)  # per agent (offset, size), if declared
        self.types = [_agent_type(a) for a in self.agents]
        self.has_average, self.average_threshold, self.peak_threshold = [], [], []
        for a in self.agents:
            info = infos.get(a, {}) if isinstance(infos.get(a, {}), dict) else {}
            self.has_average.append(bool(info.get("has_average_constraint", True)))
            self.average_threshold.append(self._threshold(average_threshold, a, info, "average_threshold", where))
            self.peak_threshold.append(self._threshold(peak_threshold, a, info, "peak_threshold", where))
        if hasattr(env, "close"):
            env.close()

    def _threshold(self, given, agent, info, key, where):
        if given is not None:
            v = given.get(agent) if isinstance(given, dict) else given
            if v is None:
                raise ContractError(f"{key}: no value for agent {agent!r} in {given!r}")
            return float(v)
        if key not in info:
            raise ContractError(f"{where}: reset()'s infos[{agent!r}] has no {key!r}; put it there or pass "
                                f"{key}= to depaint.train")
        return float(info[key])

    def streams(self, num_envs, seed, stream):
        return Streams(self, num_envs, seed, stream)


class Streams:
    """B copies of the environment for one agent-environment stream, stepped
    together as the C++ tasks are: arrays in, arrays out."""

    def __init__(self, spec, num_envs, seed, stream):
        self.spec = spec
        self.n = len(spec.agents)
        self.envs = []
        for b in range(num_envs):
            env = spec.factory()
            if list(getattr(env, "possible_agents", [])) != spec.agents:
                raise ContractError(f"the factory's copy {b} has possible_agents {getattr(env, 'possible_agents', None)}"
                                    f", the first had {spec.agents}")
            self.envs.append(env)
        # What a step gives the trainer, written in place by _core.step_copies (python/protocol.cpp).
        self.state = np.zeros((num_envs, spec.state_dim), np.float32)
        self.margin = np.zeros((num_envs, self.n))  # an agent's last peak margin stays once it is done
        self.reward = np.zeros((num_envs, self.n))
        self.utility = np.zeros((num_envs, self.n))
        self.agent_done = np.zeros((num_envs, self.n), np.uint8)
        self.episode_done = np.zeros(num_envs, np.uint8)
        self.live = [[] for _ in range(num_envs)]  # live[b]: indices of copy b's live agents
        # Where each agent's observation sits in the state (without state()): [offset, offset + size).
        self.offsets = np.concatenate([[0], np.cumsum(spec.obs_sizes)]).astype(int).tolist()
        # Which copies still run and when an episode ends: the C++ episode stepper (env/episodes.hpp).
        self.episodes = _core.EpisodeStepper(num_envs, spec.horizon)
        self.t = 0  # the step last taken (1..H), for messages
        # Constructed tasks are already reset: copy b from its own seed; later resets continue its stream.
        for b in range(num_envs):
            self._reset_copy(b, _core.stream_seed(seed, stream, b))

    def _where(self, b, what):
        return f"{type(self.envs[b]).__name__} (copy {b}) {what}"

    def _state_row(self, b, observations, expected, what, state=_MISSING):
        """Copy b's state after reset() or step(): from state() (``state``: its result, if
        already called), or from the observations of the agents in ``expected`` (every
        agent live before the call)."""
        env = self.envs[b]
        if self.spec.has_state:
            s = env.state() if state is _MISSING else state
            if type(s) is np.ndarray and s.ndim == 1 and s.size == self.spec.state_dim and s.dtype.kind == "f":
                self.state[b] = s
                return
            s = np.asarray(s, dtype=np.float32).reshape(-1)
            if s.size != self.spec.state_dim:
                raise ContractError(f"{self._where(b, what)}: state() has {s.size} numbers, "
                                    f"expected {self.spec.state_dim}")
            self.state[b] = s
            return
        row, agents, offsets = self.state[b], self.spec.agents, self.offsets
        for i in expected:
            o = observations.get(agents[i], _MISSING)
            lo, hi = offsets[i], offsets[i + 1]
            if type(o) is np.ndarray and o.size == hi - lo and o.dtype.kind == "f":
                row[lo:hi] = o.reshape(-1)
            else:
                row[lo:hi] = _observation(o, agents[i], hi - lo, self._where(b, what))

    def _reset_copy(self, b, seed):
        what = "reset()"
        observations, _ = _check_reset(self.envs[b].reset() if seed is None else self.envs[b].reset(seed=seed),
                                       self._where(b, what))
        self.live[b] = list(range(self.n))
        self._state_row(b, observations, self.live[b], what)
        self.margin[b] = 0.0
        _check_finite(self, None, None, None, [b], what)

    def reset(self):
        for b in range(len(self.envs)):
            self._reset_copy(b, None)
        self.episodes.start()
        return self.state

    def states(self):
        return self.state

    def step(self, actions):
        """One step of every running copy: ``actions`` (B, n) int32. The loop over the copies is
        _core.step_copies (python/protocol.cpp); it calls the environments as a Python loop would
        (step() with the live agents' actions, then state()) and hands what its fast reads do not
        take to _read_step and _state_row, and non-finite numbers to _raise_non_finite."""
        self.t = self.episodes.t + 1  # the step now being taken
        _core.step_copies(self, actions)
        return self.state, self.reward, self.utility, self.margin, self.agent_done, self.episode_done

    def _raise_non_finite(self, stepped):
        _check_finite(self, self.reward, self.utility, self.margin, stepped, f"step() {self.t}")

    def _read_step(self, b, result, live, mm):
        """Copy b's step() result, every part checked (where step_copies' fast read declined):
        (observations, rewards row, utilities row, agent_done row, still live, terminated), or a
        ContractError. ``mm``: the copy's peak margins (a list, updated in place)."""
        agents, n = self.spec.agents, self.n
        if not (type(result) is tuple and len(result) == 5):
            _bad_step_result(self._where(b, f"step() {self.t}"))
        observations, rewards, terminations, truncations, infos = result
        if not (isinstance(observations, dict) and isinstance(rewards, dict) and isinstance(terminations, dict)
                and isinstance(truncations, dict) and isinstance(infos, dict)):
            _bad_step_result(self._where(b, f"step() {self.t}"))
        where = self._where(b, f"step() {self.t}")
        rr, uu, dd = [0.0] * n, [0.0] * n, [1] * n
        terminated = False
        still = []
        for i in live:
            a = agents[i]
            rr[i] = _number_value(rewards.get(a, _MISSING), f"rewards[{a!r}]", where, "reward")
            uu[i] = _number(infos, a, "utility", where)
            mm[i] = _number(infos, a, "peak_margin", where)
            if terminations.get(a, False):
                terminated = True
            elif not truncations.get(a, False):
                still.append(i)
                dd[i] = 0
        return observations, rr, uu, dd, still, terminated


# --- the contract's checks (each names the copy, the step, the agent and the key) ---


def _bad_step_result(where):
    raise ContractError(f"{where}: step() must return (observations, rewards, terminations, truncations, infos), "
                        f"five dicts keyed by agent")


def _number_value(v, key, where, what):
    """A real number (int, float, numpy scalar), not a bool, a string or None."""
    if v is _MISSING:
        raise ContractError(f"{where}: {key} is missing (every live agent needs its {what})")
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.integer, np.floating)):
        raise ContractError(f"{where}: {key} must be a number, got {type(v).__name__} {v!r}")
    return float(v)


def _observation(o, agent, size, where):
    if o is _MISSING:
        raise ContractError(f"{where}: observations has no entry for live agent {agent!r} (every agent live "
                            f"before the call needs its observation)")
    return _flat_obs(o, agent, size, where)


def _check_finite(streams, reward, utility, margin, copies, what):
    """NaN or inf in what a step returned would poison the training: name the first one."""
    if not copies:
        return
    checks = [("state", streams.state)] + ([] if reward is None else
                                          [("rewards", reward), ("utility", utility), ("peak_margin", margin)])
    for key, values in checks:
        if np.isfinite(values[copies]).all():
            continue
        for b in copies:
            bad = np.flatnonzero(~np.isfinite(values[b]))
            if bad.size == 0:
                continue
            k = int(bad[0])
            where = streams._where(b, what)
            if key != "state":
                agent = streams.spec.agents[k]
                field = f"rewards[{agent!r}]" if key == "rewards" else f"infos[{agent!r}][{key!r}]"
                raise ContractError(f"{where}: {field} is {values[b, k]} (agent {agent!r}); every number must be finite")
            if streams.spec.has_state:
                raise ContractError(f"{where}: state() number {k} is {values[b, k]}; every number must be finite")
            i = int(np.searchsorted(streams.offsets, k, side="right") - 1)
            agent = streams.spec.agents[i]
            raise ContractError(f"{where}: observations[{agent!r}] number {k - streams.offsets[i]} is "
                                f"{values[b, k]} (agent {agent!r}); every number must be finite")


def check_unique_agents(agents, where):
    seen = set()
    dup = sorted({a for a in agents if a in seen or seen.add(a)})
    if dup:
        raise ContractError(f"{where}: possible_agents names {dup} more than once; each agent needs its own name")
