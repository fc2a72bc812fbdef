"""Iterations per second of depaint.train on a built-in task, directly and
through the Python-environment protocol (env=factory), and the learning gain on
a small pure-Python environment over a few seeds (docs/performance.md).

    PYTHONPATH=build/python /usr/bin/python3 python/bench/train_bench.py --iterations 50
"""
import argparse
import csv
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

import numpy as np  # noqa: E402

import depaint  # noqa: E402
from depaint.envs import cooperative_navigation_v0  # noqa: E402


def rate(out, **kwargs):
    t0 = time.perf_counter()
    r = depaint.train(out=out, plot=False, eval_episodes=1, **kwargs)
    return r["iterations_done"] / (time.perf_counter() - t0)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--iterations", type=int, default=50)
    p.add_argument("--seeds", type=int, default=4)
    p.add_argument("--learn-iterations", type=int, default=150)
    args = p.parse_args()
    from test_custom_env import LineEnv

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for agents in (3,):
            built_in = rate(tmp / "a", iterations=args.iterations, agents=agents, threads=1)
            ours = rate(tmp / "b", iterations=args.iterations, threads=1,
                        env=lambda: cooperative_navigation_v0.parallel_env(agents=agents))
            line = rate(tmp / "c", iterations=args.iterations, threads=1, env=LineEnv)
            print(f"cooperative navigation, {agents} agents, B=10, H=20: built-in {built_in:.1f} it/s, "
                  f"through the protocol {ours:.1f} it/s ({built_in / ours:.1f}x); LineEnv {line:.1f} it/s")
        for seed in range(args.seeds):
            r = depaint.train(env=LineEnv, out=tmp / f"s{seed}", seed=seed, iterations=args.learn_iterations,
                              batch=10, plot=False)
            with open(r["metrics_path"]) as f:
                ret = np.array([float(row["objective_return"]) for row in csv.DictReader(f)])
            print(f"LineEnv seed {seed}: objective return first 20 {ret[:20].mean():.2f}, "
                  f"last 20 {ret[-20:].mean():.2f}, gain {ret[-20:].mean() - ret[:20].mean():.2f}")


if __name__ == "__main__":
    main()
