"""What depaint.train(env=...)'s protocol costs (docs/python.md, "Speed").

    PYTHONPATH=build/python .venv/bin/python python/bench/protocol_bench.py
    .venv/bin/python python/bench/protocol_bench.py --compare OLD/python build/python --rounds 3

Cooperative navigation (n = 3, B = 10, H = 20, threads = 1), measured in CPU time
(time.process_time), which other jobs sharing the cores change far less than wall
time; wall time is printed too.

- per copy-step: a built-in parallel_env stepped by a plain Python loop (step() with
  a dict of actions, then state(): the environment's own cost), and the same copies
  stepped through the protocol's Streams (what the trainer calls); the difference
  is the protocol's wrapper.
- per iteration of the training loop (iteration 1 to the last, the best of 3 runs):
  depaint.train on the built-in task, and on the same task through the protocol
  (env=lambda: cooperative_navigation_v0.parallel_env(), the same numbers bit for
  bit); their ratio is the protocol's overhead.

--compare runs each build (its PYTHONPATH) in its own process, interleaved, for
--rounds rounds, so that two builds meet the same machine load.
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

B, H, N = 10, 20, 3
COPY_STEPS = B * H * N  # Python step() calls per iteration: B copies x H steps x N agents' streams


def per_copy_step(reps=50):
    """CPU microseconds per copy-step: (the environment alone, through the protocol's Streams)."""
    from depaint import _custom_env
    from depaint.envs import cooperative_navigation_v0

    factory = cooperative_navigation_v0.parallel_env
    actions = np.random.default_rng(0).integers(0, 5, (reps, H, B, N)).astype(np.int32)

    envs = [factory() for _ in range(B)]
    for b, env in enumerate(envs):
        env.reset(seed=b)
    names = envs[0].possible_agents
    c0 = time.process_time()
    for r in range(reps):
        for env in envs:
            env.reset()
        for t in range(H):
            rows = actions[r, t].tolist()
            for env, row in zip(envs, rows):
                env.step({names[i]: row[i] for i in range(N)})
                env.state()
    alone = (time.process_time() - c0) / (reps * H * B)

    streams = _custom_env.Spec(factory, H).streams(B, 1, 0)
    c0 = time.process_time()
    for r in range(reps):
        streams.reset()
        for t in range(H):
            streams.step(actions[r, t])
    through = (time.process_time() - c0) / (reps * H * B)
    return alone * 1e6, through * 1e6


def per_iteration(iterations=30, repeats=3):
    """Seconds per iteration of the training loop, (wall, CPU), for (built in, through the protocol)."""
    import depaint
    from depaint.envs import cooperative_navigation_v0

    def best(out, **kwargs):
        result = [float("inf"), float("inf")]
        for k in range(repeats):
            stamps = []
            depaint.train(out=f"{out}_{k}", plot=False, eval_episodes=1, threads=1, iterations=iterations,
                          callback=lambda row: stamps.append((time.perf_counter(), time.process_time())), **kwargs)
            for j in (0, 1):
                result[j] = min(result[j], (stamps[-1][j] - stamps[1][j]) / (len(stamps) - 2))
        return result

    with tempfile.TemporaryDirectory() as tmp:
        built_in = best(f"{tmp}/a", agents=N, batch=B, horizon=H)
        protocol = best(f"{tmp}/b", batch=B, horizon=H, env=lambda: cooperative_navigation_v0.parallel_env(agents=N))
    return built_in, protocol


def measure(iterations):
    alone, through = per_copy_step()
    built_in, protocol = per_iteration(iterations)
    return {"alone": alone, "through": through, "built_in": built_in, "protocol": protocol}


def report(label, m):
    (bw, bc), (pw, pc) = m["built_in"], m["protocol"]
    print(f"{label}per copy-step (CPU): the environment alone {m['alone']:.1f} us, through the protocol "
          f"{m['through']:.1f} us (the wrapper {m['through'] - m['alone']:.1f} us); per iteration: CPU built-in "
          f"{bc * 1e3:.1f} ms, protocol {pc * 1e3:.1f} ms ({pc / bc:.2f}x, {(pc - bc) / COPY_STEPS * 1e6:.1f} us per "
          f"copy-step more); wall {bw * 1e3:.1f} / {pw * 1e3:.1f} ms ({pw / bw:.2f}x)", flush=True)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--iterations", type=int, default=30)
    p.add_argument("--compare", nargs="+", metavar="PYTHONPATH", help="builds to run interleaved, each its PYTHONPATH")
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--json", action="store_true", help=argparse.SUPPRESS)  # one measurement, as JSON (--compare)
    args = p.parse_args()
    if args.json:
        print(json.dumps(measure(args.iterations)))
        return
    if not args.compare:
        report("", measure(args.iterations))
        return
    ratios = {path: [] for path in args.compare}
    for r in range(args.rounds):
        for path in args.compare:
            env = dict(os.environ, PYTHONPATH=path, OPENBLAS_NUM_THREADS="1")
            out = subprocess.run([sys.executable, __file__, "--json", "--iterations", str(args.iterations)], env=env,
                                 capture_output=True, text=True, check=True).stdout
            m = json.loads(out)
            report(f"round {r}, {path}: ", m)
            ratios[path].append(m["protocol"][1] / m["built_in"][1])
    for path, rs in ratios.items():
        print(f"{path}: CPU ratio protocol / built-in, rounds sorted: " + ", ".join(f"{x:.2f}" for x in sorted(rs)))


if __name__ == "__main__":
    main()
