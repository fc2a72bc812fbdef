"""Saved teams (policy.bin, docs/formats.md) as numpy: ``load_policy(path)``.

A policy file holds every agent's local copy of the whole team's parameters.
Execution is decentralized, as in ``depaint eval``: member j acts from block j
of agent j's own copy, through the learner's own team policy
(``_core.TeamPolicy``, algo/team_policy.hpp), for every file: a team trained
on a Python environment that this process never registered gets its task's
layout from the [env] section the file saved (python/saved_task.hpp). Weights are shown in
PyTorch's layout (``weight`` [out, in], ``bias`` [out]) with the names of an
``nn.Sequential(Linear, ReLU, Linear, ReLU, Linear)``; the forward pass itself
runs in the C++ network code (nn::Mlp), so probabilities are those of the C++
evaluation.

DePAint files hold policy networks ([state_dim, 128, 64, 5], log-softmax over
the 5 actions) acting on the global state. CMIX files (config ``algorithm =
"cmix"``) hold per-agent Q networks ([4, hidden, K*5]) acting on the agent's
own four numbers; a CMIX team acts greedily (argmax over actions of the
minimum over the K components, ties to the lowest action), as its evaluation
does, so its ``probabilities`` are one-hot and ``greedy`` makes no difference.
"""
import numpy as np

from . import _core
from .env import agent_names


class Member:
    """One team member's network: ``layer_sizes``, ``weights`` / ``biases``
    (PyTorch layout), ``activations`` (one per layer: "relu" for hidden
    layers, then "log_softmax" for a policy or "linear" for a Q network), and
    ``params``, the flat float32 block as stored (W_l column-major, then b_l)."""

    def __init__(self, layer_sizes, params, output):
        self.layer_sizes = list(layer_sizes)
        self.params = np.ascontiguousarray(params, dtype=np.float32)
        self.weights, self.biases = [], []
        off = 0
        for fan_in, fan_out in zip(self.layer_sizes[:-1], self.layer_sizes[1:]):
            # Column-major (out x in) is row-major (in, out): transpose for [out, in].
            self.weights.append(self.params[off:off + fan_in * fan_out].reshape(fan_in, fan_out).T.copy())
            off += fan_in * fan_out
            self.biases.append(self.params[off:off + fan_out].copy())
            off += fan_out
        if off != self.params.size:
            raise ValueError(f"layer sizes {self.layer_sizes} need {off} parameters, the block has {self.params.size}")
        self.activations = ["relu"] * (len(self.weights) - 1) + [output]

    def state_dict(self):
        """{"0.weight": [out, in], "0.bias": [out], "2.weight": ...}: loads into
        ``torch.nn.Sequential(Linear, ReLU, ..., Linear)`` (converted to tensors)."""
        d = {}
        for layer, (w, b) in enumerate(zip(self.weights, self.biases)):
            d[f"{2 * layer}.weight"] = w
            d[f"{2 * layer}.bias"] = b
        return d

    def forward(self, inputs):
        """Raw network output (logits or Q values) for inputs [N, in], in numpy
        (reference implementation of the layout; ``Team`` acts through the C++ team policy)."""
        x = np.asarray(inputs, dtype=np.float32)
        for layer, (w, b) in enumerate(zip(self.weights, self.biases)):
            x = x @ w.T + b
            if layer + 1 < len(self.weights):
                x = np.maximum(x, 0)
        return x


class Team:
    """A saved team. ``act(observations)`` and ``probabilities(observations)``
    take what the environments give:

    - a dict {agent name: observation} (ParallelEnv) -> a dict {agent: ...};
    - an array [n, D] (one copy, row j is agent j's observation) -> [n] / [n, 5];
    - an array [B, n, D] (BatchedEnv) -> [B, n] / [B, n, 5].

    Observations may be the global state (D = state_dim, what the
    environments give) or, for CMIX teams, also the agent's own 4 numbers.
    """

    def __init__(self, data, path="<memory>"):
        self.path = str(path)
        self.algorithm = data["algorithm"]
        self.num_agents = int(data["num_agents"])
        self.layer_sizes = list(data["layer_sizes"])
        self.state_dim = int(data["state_dim"])
        self.config_toml = data["config_toml"]
        self.agents = agent_names(data["agent_types"])
        self.copies = list(data["theta"])  # copies[i]: agent i's local copy of the team (n * P floats)
        p = self.copies[0].size // self.num_agents
        self.params_per_member = p
        facts = _core.learner_facts(self.algorithm)
        # A greedy learner's members are Q networks (CMIX); a learner of local observations
        # reads each agent's own slice of the state (the task's layout).
        self.is_cmix = facts["acts_greedily"]
        self.local_observations = facts["local_observations"]
        output = "linear" if self.is_cmix else "log_softmax"
        self.members = [Member(self.layer_sizes, self.copies[j][j * p:(j + 1) * p], output)
                        for j in range(self.num_agents)]
        self.num_actions = int(data["num_actions"])
        self.layout = [tuple(s) for s in data["local_observation"]]
        self.components = self.layer_sizes[-1] // self.num_actions if self.is_cmix else 1  # CMIX's K
        self._rng = np.random.default_rng()
        # The learner's own team policy (the C++ evaluation's).
        self._policy = _core.TeamPolicy(self.path)

    def __repr__(self):
        return f"Team({self.algorithm}, {self.num_agents} agents, layers {self.layer_sizes}, from {self.path})"

    # --- observations in, per-member inputs out ---
    def _stack(self, observations):
        """-> (array [B, n, D], how to give results back)."""
        if isinstance(observations, dict):
            unknown = [a for a in observations if a not in self.agents]
            if unknown:
                raise KeyError(f"unknown agent(s) {unknown}; this team's agents are {self.agents}")
            present = [a for a in self.agents if a in observations]
            if not present:
                raise ValueError("no observations: the dict is empty")
            rows = [np.asarray(observations[a], dtype=np.float32) for a in present]
            shapes = {r.shape for r in rows}
            if len(shapes) != 1 or len(rows[0].shape) != 1:
                raise ValueError(f"each observation must be a vector of one size, got shapes {sorted(shapes)}")
            x = np.zeros((1, self.num_agents, rows[0].shape[0]), dtype=np.float32)
            for a, r in zip(present, rows):
                x[0, self.agents.index(a)] = r
            _check_finite_observations(x, self.agents)
            return x, ("dict", present)
        x = np.asarray(observations, dtype=np.float32)
        if x.ndim == 2:
            return self._check_array(x[None]), ("single", None)
        if x.ndim == 3:
            return self._check_array(x), ("batch", None)
        raise ValueError(f"observations must be a dict, an array [n, D] or [B, n, D], got shape {x.shape}")

    def _check_array(self, x):
        if x.shape[1] != self.num_agents:
            raise ValueError(f"observations have {x.shape[1]} agents, the team has {self.num_agents} "
                             f"(shape {x.shape})")
        _check_finite_observations(x, self.agents)
        return x

    def _give_back(self, values, how):
        kind, present = how
        if kind == "dict":
            return {a: values[0, self.agents.index(a)] for a in present}
        return values[0] if kind == "single" else values

    def _probabilities(self, x):
        """[B, n, A] float64 probabilities of every member's action."""
        d = x.shape[2]
        if d == self.state_dim:
            # Global states: the learner's team policy, member j on its own row.
            if np.all(x == x[:, :1]):
                return self._policy.act(np.ascontiguousarray(x[:, 0, :]))[1]
            out = np.zeros((x.shape[0], self.num_agents, self.num_actions))
            for j in range(self.num_agents):
                out[:, j, :] = self._policy.act(np.ascontiguousarray(x[:, j, :]))[1][:, j, :]
            return out
        if self.local_observations and self.layout and d == self.layer_sizes[0]:
            # Own observations: each in its declared slice of a state; member j reads only its slice.
            states = np.zeros((x.shape[0], self.state_dim), np.float32)
            for j, (offset, size) in enumerate(self.layout):
                states[:, offset:offset + size] = x[:, j, :]
            return self._policy.act(states)[1]
        raise ValueError(f"observations have {d} numbers per agent, the team takes the {self.state_dim}-number "
                         f"global state" + (f" (or each agent's own {self.layer_sizes[0]} numbers)"
                                            if self.local_observations else ""))

    def probabilities(self, observations):
        """pi(a | observation) of every agent's 5 actions."""
        x, how = self._stack(observations)
        p = self._probabilities(x)
        if how[0] == "dict":
            return {a: p[0, self.agents.index(a)] for a in how[1]}
        return self._give_back(p, how)

    def act(self, observations, greedy=False, seed=None):
        """Every agent's action: sampled from its policy (``seed`` fixes the
        draws; None continues the team's own generator) or, with
        ``greedy=True``, the most probable one (ties: lowest index)."""
        x, how = self._stack(observations)
        p = self._probabilities(x)
        if greedy or self.is_cmix:
            a = np.argmax(p, axis=-1)
        else:
            rng = self._rng if seed is None else np.random.default_rng(seed)
            c = np.cumsum(p, axis=-1)
            u = rng.random(p.shape[:-1] + (1,)) * c[..., -1:]
            a = np.minimum((u >= c).sum(axis=-1), self.num_actions - 1)
        a = a.astype(np.int64)
        if how[0] == "dict":
            return {k: int(a[0, self.agents.index(k)]) for k in how[1]}
        return self._give_back(a, how)


def load_policy(path):
    """Read a policy.bin (DePAint or CMIX) into a Team. Raises ValueError /
    RuntimeError naming the file and the problem for a bad file."""
    import os

    if not isinstance(path, (str, bytes, os.PathLike)):  # os.stat would take an int as a file descriptor
        raise TypeError(f"load_policy: path must be a str or os.PathLike, got {type(path).__name__}")
    path = os.fsdecode(path)
    _check_regular_file(path)
    return Team(_core.read_policy(str(path)), path)


def _check_regular_file(path):
    """A device, FIFO or directory would be read forever (/dev/zero) or block (a FIFO): refuse it first."""
    import os
    import stat

    try:
        mode = os.stat(path).st_mode
    except OSError as e:
        raise ValueError(f"{path}: cannot read the policy file: {e.strerror}") from None
    if not stat.S_ISREG(mode):
        raise ValueError(f"{path}: not a regular file (a policy file is a policy.bin written by depaint train)")


def _check_finite_observations(x, agents):
    """NaN or inf in an observation would give NaN probabilities, and act() a silent action 0."""
    if np.isfinite(x).all():
        return
    b, j, k = (int(v) for v in np.argwhere(~np.isfinite(x))[0])
    raise ValueError(f"the observation of {agents[j]!r} (copy {b}) has {x[b, j, k]} at number {k}; "
                     f"observations must be finite")
