"""The predator-prey task: ``parallel_env(**config)`` (PettingZoo's parallel
API; ``env`` is the same) and ``batched_env(num_envs, **config)``. See docs/python.md."""
from ..env import task_functions

parallel_env, env, batched_env = task_functions("predator_prey")
