"""The two particle-world tasks in Python: a PettingZoo-style parallel
environment (``ParallelEnv``, one copy, dicts keyed by agent name) and a
batched numpy environment (``BatchedEnv``, B copies, arrays shaped [B, n, ...],
one C++ call per step). Both run the C++ tasks of src/env unchanged.

Observations: every agent observes the *global state* (every agent's four
numbers concatenated, agent 0 first; spec "global state"), because that is
what DePAint's policies act on. ``local_observation(obs, i)`` cuts agent i's
own observation out of it: the slice of the state the task declares for that
agent (``env.observation_layout``: per agent (offset, size); the built-in
tasks' agent i owns numbers 4i..4i+3).

Episodes follow the C++ tasks: all agents end together, on termination (in
cooperative navigation every agent is within 0.15 of its landmark at once) or
on truncation at the horizon H; ``infos[agent]["at_goal"]`` says whether that
one agent is at its landmark now.
"""
import numbers
import os
import warnings

import numpy as np

from . import _config, _core
from .spaces import Box, Discrete

try:  # the real PettingZoo base class where PettingZoo is installed (SuperSuit's wrappers check it)
    from pettingzoo.utils.env import ParallelEnv as _ParallelBase
    HAVE_PETTINGZOO = True
except ImportError:  # pragma: no cover - the package works without PettingZoo
    _ParallelBase = object
    HAVE_PETTINGZOO = False

RENDER_MODES = ("rgb_array", "human")

NUM_ACTIONS = _core.NUM_ACTIONS  # the built-in tasks': 0: -x, 1: +x, 2: -y, 3: +y, 4: none (a task's own: its shape)


def agent_names(types):
    """Agent names from per-agent types: ``agent_0, agent_1, ...`` or
    ``predator_0, ..., prey_0, ...`` (numbered within each type)."""
    counts = {}
    names = []
    for t in types:
        names.append(f"{t}_{counts.get(t, 0)}")
        counts[t] = counts.get(t, 0) + 1
    return names


def local_observation(observation, agent_index, layout=None):
    """Agent ``agent_index``'s own observation out of a global state (last axis):
    the slice ``layout[agent_index]`` = (offset, size) that the task declares
    (an environment's ``observation_layout``); without one, the built-in tasks'
    layout for a state of that size."""
    x = np.asarray(observation)
    if x.ndim < 1 or x.dtype == object:
        raise ValueError(f"observation must be an array of numbers with the state on its last axis, got {observation!r:.60}")
    if layout is None:
        layout = _core.builtin_observation_layout(int(x.shape[-1]))
    if not 0 <= agent_index < len(layout):
        raise IndexError(f"agent {agent_index} is not one of the layout's {len(layout)} agents")
    offset, size = layout[agent_index]
    return x[..., offset:offset + size]


def _task_overrides(task, kwargs):
    for reserved in ("name", "env__name"):
        if reserved in kwargs:
            raise TypeError(f"{reserved}: the task is fixed by the environment module ({task})")
    return ["env.name=" + task] + _config.overrides(kwargs)


class ParallelEnv(_ParallelBase):
    """PettingZoo's parallel API over one copy of a task (a ``pettingzoo.ParallelEnv``
    when pettingzoo is importable).

    Build it with ``depaint.envs.cooperative_navigation_v0.parallel_env(...)``
    or ``predator_prey_v0.parallel_env(...)``. It pickles: the copy keeps its
    keyword arguments, its last reset seed and the actions since, and rebuilds
    its C++ state from them (SuperSuit's vector wrappers, multiprocessing).
    """

    metadata = {"render_modes": list(RENDER_MODES), "is_parallelizable": True, "render_fps": 10}

    def __init__(self, task, render_mode=None, config=None, render_size=400, max_cycles=None, **kwargs):
        self._init_args = dict(task=task, render_mode=render_mode, config=config, render_size=render_size,
                               max_cycles=max_cycles, **kwargs)
        if render_mode not in (None,) + RENDER_MODES:
            raise ValueError(f"render_mode must be None, 'rgb_array' or 'human', got {render_mode!r}")
        if isinstance(render_size, bool) or not isinstance(render_size, numbers.Integral) or not 16 <= render_size <= 4096:
            raise ValueError(f"render_size must be an integer in 16..4096, got {render_size!r}")
        kwargs = _max_cycles_as_horizon(max_cycles, kwargs)
        self._batch = _core.Batch("" if config is None else str(config), _task_overrides(task, kwargs), 1,
                                  render_mode is not None)
        self.render_mode = render_mode
        self.render_size = int(render_size)
        self.metadata = dict(self.metadata, name=task + "_v0")
        b = self._batch
        self.possible_agents = agent_names(b.agent_types)
        self.agents = []
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        self.num_agents_total = b.num_agents
        self.horizon = b.horizon
        self.max_cycles = b.horizon
        self.state_space = Box(-np.inf, np.inf, (b.state_dim,), np.float32)
        self.observation_spaces = {a: Box(-np.inf, np.inf, (b.state_dim,), np.float32) for a in self.possible_agents}
        self.action_spaces = {a: Discrete(b.num_actions) for a in self.possible_agents}
        self.observation_layout = [tuple(s) for s in b.local_observation]  # per agent: (offset, size) of the state
        self._thresholds = [{"average_threshold": c, "peak_threshold": k, "has_average_constraint": h}
                            for c, k, h in zip(b.average_thresholds, b.peak_thresholds, b.has_average)]
        # step()'s infos[agent] with every key in place (step_dicts copies one and sets the numbers).
        self._step_infos = [dict(t, utility=0.0, peak_margin=0.0, cost=0.0, at_goal=False,
                                 **{f: 0.0 for f in b.figure_infos}) for t in self._thresholds]
        self._closed = False
        self._episode = None  # [reset seed, unseeded resets since it, action rows since the last reset]
        self._np_random = None
        self._np_random_seed = None
        self._window = None

    # --- PettingZoo's attributes ---
    @property
    def unwrapped(self):
        return self

    @property
    def num_agents(self):
        return len(self.agents)

    @property
    def max_num_agents(self):
        return len(self.possible_agents)

    @property
    def np_random(self):
        """The environment's own numpy Generator (gymnasium's convention): seeded by
        ``reset(seed=...)``, from entropy before that."""
        if self._np_random is None:
            self._np_random, self._np_random_seed = _np_random(None)
        return self._np_random

    @property
    def np_random_seed(self):
        self.np_random  # noqa: B018 - creates it
        return self._np_random_seed

    @property
    def config_toml(self):
        """The resolved configuration (TOML text, every key)."""
        return self._batch.config_toml

    def observation_space(self, agent):
        try:
            return self.observation_spaces[agent]
        except KeyError:
            raise KeyError(f"unknown agent {agent!r}; agents are {self.possible_agents}") from None

    def action_space(self, agent):
        try:
            return self.action_spaces[agent]
        except KeyError:
            raise KeyError(f"unknown agent {agent!r}; agents are {self.possible_agents}") from None

    # --- the episode ---
    def reset(self, seed=None, options=None):
        """New episode; the same ``seed`` gives the same episode and seeds ``np_random``
        and every agent's spaces. Without a seed: the first reset draws one from
        entropy (so unseeded copies differ), later ones continue the streams.
        Returns (observations, infos)."""
        self._check_open()
        if seed is not None:
            seed = _check_seed(seed)
            self._np_random, self._np_random_seed = _np_random(seed)
            for i, a in enumerate(self.possible_agents):
                self.action_spaces[a].seed(seed + i)
                self.observation_spaces[a].seed(seed + i)
        elif self._episode is None:
            seed = _entropy_seed()
        if seed is not None:
            obs = self._batch.reset(seed)
            self._episode = [seed, 0, []]
        else:
            obs = self._batch.reset(None)
            self._episode[1] += 1
            self._episode[2] = []
        self.agents = list(self.possible_agents)
        observations = {a: obs[0, i] for i, a in enumerate(self.agents)}
        infos = {a: dict(self._thresholds[i]) for i, a in enumerate(self.agents)}
        return observations, infos

    def step(self, actions):
        """``actions``: {agent: int in 0..4} for every live agent. Returns
        (observations, rewards, terminations, truncations, infos)."""
        self._check_open()
        if not self.agents:
            raise RuntimeError("step() with no live agents: every agent is done (or reset() was never "
                               "called); call reset() to start a new episode")
        if not isinstance(actions, dict):
            raise TypeError(f"actions must be a dict {{agent: action}}, got {type(actions).__name__}")
        fast = self._batch.step_dicts(actions, self.agents, self._index, self._step_infos)
        if fast is not None:  # every live agent with an integer action in range: stepped in one C++ call
            observations, rewards, terminations, truncations, infos, row, self.agents = fast
            self._episode[2].append(row)
            return observations, rewards, terminations, truncations, infos
        row = np.full((1, len(self.possible_agents)), NUM_ACTIONS - 1, dtype=np.int64)
        for agent, action in actions.items():
            if agent not in self._index:
                raise KeyError(f"unknown agent {agent!r}; agents are {self.possible_agents}")
            if agent not in self.agents:
                raise ValueError(f"agent {agent!r} is done and cannot act; live agents are {self.agents}")
            row[0, self._index[agent]] = _action_value(agent, action)
        if len(actions) != len(self.agents):
            missing = [a for a in self.agents if a not in actions]
            raise ValueError(f"no action for live agent(s) {missing}")
        obs, reward, term, trunc, info = self._batch.step(row)
        self._episode[2].append(row)
        live = self.agents
        reward, term, trunc = reward[0].tolist(), term[0].tolist(), trunc[0].tolist()
        utility, margin = info["utility"][0].tolist(), info["peak_margin"][0].tolist()
        cost, at_goal = info["cost"][0].tolist(), info["at_goal"][0].tolist()
        figures = {name: float(info[name][0]) for name in self._batch.figure_infos}  # copy 0's, shared by its agents
        observations, rewards, terminations, truncations, infos = {}, {}, {}, {}, {}
        for a in live:
            i = self._index[a]
            observations[a] = obs[0, i]
            rewards[a] = reward[i]
            terminations[a] = term[i]
            truncations[a] = trunc[i]
            d = dict(self._thresholds[i])
            d["utility"] = utility[i]
            d["peak_margin"] = margin[i]
            d["cost"] = cost[i]
            d["at_goal"] = at_goal[i]
            d.update(figures)
            infos[a] = d
        self.agents = [a for a in live if not (term[self._index[a]] or trunc[self._index[a]])]
        return observations, rewards, terminations, truncations, infos

    def state(self):
        """The global state (every agent's four numbers, agent 0 first)."""
        self._check_open()
        return self._batch.state()[0]

    def render(self):
        """``render_mode="rgb_array"``: the current state drawn by the Cairo renderer of
        ``depaint render``, a (render_size, render_size, 3) uint8 array.
        ``render_mode="human"``: the same picture in a window (pygame), or a
        RuntimeError where there is no display."""
        self._check_open()
        if self.render_mode is None:
            warnings.warn("render() without a render_mode: pass render_mode='rgb_array' or 'human' to parallel_env()")
            return None
        if self.render_mode == "human":
            self._show(self._batch.render(self.render_size))
            return None
        return self._batch.render(self.render_size)

    def _show(self, frame):
        if self._window is None:
            self._window = _Window(self.metadata["name"], self.render_size)
        self._window.show(frame)

    def close(self):
        self._closed = True
        self.agents = []
        if self._window is not None:
            self._window.close()
            self._window = None

    def _check_open(self):
        if self._closed:
            raise RuntimeError("the environment is closed")

    # --- pickling: the keys, the seed and the actions since the last reset rebuild the C++ state ---
    def __getstate__(self):
        episode = None
        if self._episode is not None:
            episode = [self._episode[0], self._episode[1], [r.tolist() for r in self._episode[2]]]
        return {"init": self._init_args, "episode": episode, "agents": list(self.agents), "closed": self._closed,
                "np_random": self._np_random, "np_random_seed": self._np_random_seed,
                "action_spaces": self.action_spaces, "observation_spaces": self.observation_spaces}

    def __setstate__(self, state):
        ParallelEnv.__init__(self, **state["init"])
        episode = state["episode"]
        if episode is not None:
            seed, resets, rows = episode
            self._batch.reset(seed)
            for _ in range(resets):
                self._batch.reset(None)
            for r in rows:
                self._batch.step(np.asarray(r, dtype=np.int64))
            self._episode = [seed, resets, [np.asarray(r, dtype=np.int64) for r in rows]]
        self.agents = state["agents"]
        self._closed = state["closed"]
        self._np_random, self._np_random_seed = state["np_random"], state["np_random_seed"]
        self.action_spaces, self.observation_spaces = state["action_spaces"], state["observation_spaces"]

    def __repr__(self):
        return f"{self.metadata['name']}({len(self.possible_agents)} agents, horizon {self.horizon})"

    __str__ = __repr__


def _check_seed(seed):
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0 or seed >= 2 ** 64:
        raise ValueError(f"seed must be a non-negative integer below 2**64 or None, got {seed!r}")
    return int(seed)


def _entropy_seed():
    """A 64-bit seed from the operating system's entropy (as gymnasium seeds an unseeded reset)."""
    return int(np.random.SeedSequence().generate_state(1, np.uint64)[0])


def _np_random(seed):
    """(Generator, seed) as gymnasium.utils.seeding.np_random makes them."""
    seq = np.random.SeedSequence(seed)
    return np.random.Generator(np.random.PCG64(seq)), seq.entropy


def _max_cycles_as_horizon(max_cycles, kwargs):
    """PettingZoo's ``max_cycles`` is DePAint's horizon H (the episode is truncated after it)."""
    if max_cycles is None:
        return kwargs
    if isinstance(max_cycles, bool) or not isinstance(max_cycles, numbers.Integral) or max_cycles < 1:
        raise ValueError(f"max_cycles must be a positive integer, got {max_cycles!r}")
    for key in ("horizon", "depaint__horizon"):
        if key in kwargs and kwargs[key] != max_cycles:
            raise TypeError(f"max_cycles={max_cycles!r} and {key}={kwargs[key]!r} disagree: they are the same "
                            f"setting (the horizon); give one")
    kwargs = {k: v for k, v in kwargs.items() if k not in ("horizon", "depaint__horizon")}
    return dict(kwargs, horizon=int(max_cycles))


class _Window:
    """render_mode="human": a pygame window showing the frames (where a display exists)."""

    def __init__(self, title, size):
        headless = os.environ.get("SDL_VIDEODRIVER") in ("dummy", "offscreen")
        if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY") or headless):
            raise RuntimeError("render_mode='human' opens a window, but there is no display (DISPLAY and "
                               "WAYLAND_DISPLAY are unset); use render_mode='rgb_array' for the frames as arrays")
        os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
        try:
            import pygame
        except ImportError:
            raise RuntimeError("render_mode='human' needs pygame (pip install pygame-ce); render_mode='rgb_array' "
                               "needs nothing more") from None
        self._pygame = pygame
        pygame.display.init()
        self._screen = pygame.display.set_mode((size, size))
        pygame.display.set_caption(title)

    def show(self, frame):
        pg = self._pygame
        pg.event.pump()
        self._screen.blit(pg.surfarray.make_surface(np.ascontiguousarray(frame.swapaxes(0, 1))), (0, 0))
        pg.display.flip()

    def close(self):
        self._pygame.display.quit()


def _action_value(agent, action):
    if isinstance(action, np.ndarray):
        if action.shape != ():
            raise ValueError(f"action of {agent!r} must be a single integer, got an array of shape {action.shape}")
        action = action[()]
    if isinstance(action, (bool, np.bool_)) or not isinstance(action, numbers.Integral):
        raise TypeError(f"action of {agent!r} must be an integer 0..4, got {type(action).__name__} {action!r}")
    if not 0 <= int(action) < NUM_ACTIONS:
        raise ValueError(f"action {int(action)} of {agent!r} is out of range: expected 0..4")
    return int(action)


class BatchedEnv:
    """B copies of a task stepped together, numpy in and out.

    ``reset(seed=None) -> (observations [B, n, D] float32, infos)``;
    ``step(actions [B, n] int) -> (observations [B, n, D], rewards [B, n],
    terminations [B, n], truncations [B, n], infos)``, where infos holds arrays
    ``utility``, ``peak_margin``, ``cost`` [B, n], ``at_goal`` [B, n], ``alive``
    [B] (the copy was still running in this step), ``capture_count`` [B] and
    each of the task's other step figures by name [B] (multi_goal: ``goals_reached``).
    Episodes of all copies start together and last at most H steps (the
    training layout): a copy that terminates early is stepped on but masked
    (rewards, utilities, margins and costs read 0, ``alive`` False) until the
    horizon; after step H, call reset(). Copy b with seed s is the episode the
    ParallelEnv gives for... copy 0 only: ``reset(seed=s)`` of a ParallelEnv
    equals copy 0 of a BatchedEnv reset with the same seed.
    """

    def __init__(self, task, num_envs=1, config=None, **kwargs):
        if isinstance(num_envs, bool) or not isinstance(num_envs, numbers.Integral) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}")
        if num_envs > 2**31 - 1:
            raise ValueError(f"num_envs={num_envs}: at most 2**31 - 1 copies (and only as many as the memory holds)")
        self._batch = _core.Batch("" if config is None else str(config), _task_overrides(task, kwargs),
                                  int(num_envs), False)
        b = self._batch
        self.num_envs = b.num_envs
        self.num_agents = b.num_agents
        self.state_dim = b.state_dim
        self.horizon = b.horizon
        self.possible_agents = agent_names(b.agent_types)
        self.average_threshold = np.array(b.average_thresholds)
        self.peak_threshold = np.array(b.peak_thresholds)
        self.has_average_constraint = np.array(b.has_average, dtype=bool)
        self.observation_space = Box(-np.inf, np.inf, (self.num_envs, self.num_agents, self.state_dim), np.float32)
        self.single_observation_space = Box(-np.inf, np.inf, (self.state_dim,), np.float32)
        self.single_action_space = Discrete(b.num_actions)
        self.observation_layout = [tuple(s) for s in b.local_observation]  # per agent: (offset, size) of the state
        self._seeded = False

    @property
    def config_toml(self):
        return self._batch.config_toml

    @property
    def t(self):
        """Steps taken since the last reset."""
        return self._batch.t

    def reset(self, seed=None):
        """New episodes in every copy; without a seed the first reset draws one from
        entropy and later ones continue the streams."""
        if seed is not None:
            seed = _check_seed(seed)
        elif not self._seeded:
            seed = _entropy_seed()
        self._seeded = True
        return self._batch.reset(seed), {"average_threshold": self.average_threshold,
                                         "peak_threshold": self.peak_threshold}

    def step(self, actions):
        if not isinstance(actions, np.ndarray):
            actions = np.asarray(actions)
        return self._batch.step(actions)

    def state(self):
        """Global states, [B, D]."""
        return self._batch.state()

    def close(self):
        pass


def task_functions(task):
    """The constructors of a task module (depaint.envs.<task>_v0): ``parallel_env``,
    ``env`` (the AEC API with PettingZoo's order enforcing), ``raw_env`` (the AEC
    env unwrapped) and ``batched_env``."""

    def parallel_env(render_mode=None, config=None, render_size=400, max_cycles=None, **kwargs):
        """PettingZoo parallel environment of one copy of the task. Keyword
        arguments are the config's keys (short alias or full key with ``__``
        for the dot) with the TOML's defaults and checks; ``config=PATH``
        starts from a TOML file; ``max_cycles`` is the horizon."""
        return ParallelEnv(task, render_mode=render_mode, config=config, render_size=render_size,
                           max_cycles=max_cycles, **kwargs)

    def raw_env(**kwargs):
        """The AEC (agent-by-agent) API over ``parallel_env(**kwargs)``, without wrappers
        (PettingZoo's parallel_to_aec conversion; needs pettingzoo)."""
        conversions = _pettingzoo("raw_env()", "utils.conversions")
        return conversions.parallel_to_aec_wrapper(parallel_env(**kwargs))

    def env(**kwargs):
        """The AEC API with PettingZoo's order-enforcing wrapper (needs pettingzoo)."""
        wrappers = _pettingzoo("env()", "utils.wrappers")
        return wrappers.OrderEnforcingWrapper(raw_env(**kwargs))

    def batched_env(num_envs=1, config=None, **kwargs):
        """``num_envs`` copies stepped together on numpy arrays [B, n, ...]."""
        return BatchedEnv(task, num_envs=num_envs, config=config, **kwargs)

    return parallel_env, env, raw_env, batched_env


def _pettingzoo(what, module):
    import importlib

    try:
        return importlib.import_module("pettingzoo." + module)
    except ImportError:
        raise ImportError(f"{what} is PettingZoo's AEC API and needs pettingzoo (pip install pettingzoo); "
                          f"parallel_env() and batched_env() work without it") from None
