"""Steps per second of the Python APIs beside the C++ benchmark (docs/performance.md).

    PYTHONPATH=build/python /usr/bin/python3 python/bench/env_bench.py --cpp build/bench/env_step_bench

Cooperative navigation, n = 3, H = 20, actions drawn beforehand and cycled,
resets outside the timed region (as BM_CoopNavStep* pause timing for them).
Prints a markdown table: copy-steps per second (one copy advanced one step),
by CPU time (what Google Benchmark's items_per_second uses) and by wall time
(lower when other work shares the cores).
"""
import argparse
import json
import subprocess
import time

import numpy as np

from depaint.envs import cooperative_navigation_v0


def parallel_rate(seconds):
    env = cooperative_navigation_v0.parallel_env(agents=3)
    rng = np.random.default_rng(7)
    sets = [{a: int(x) for a, x in zip(env.possible_agents, row)} for row in rng.integers(0, 5, size=(16, 3))]
    steps, cpu, wall, k = 0, 0.0, 0.0, 0
    env.reset(seed=1)
    while cpu < seconds:
        if not env.agents:
            env.reset()
        c0, w0 = time.process_time(), time.perf_counter()
        for _ in range(100):
            if not env.agents:
                break
            env.step(sets[k % 16])
            k += 1
            steps += 1
        cpu += time.process_time() - c0
        wall += time.perf_counter() - w0
    return steps / cpu, steps / wall


def batched_rate(num_envs, seconds):
    env = cooperative_navigation_v0.batched_env(num_envs=num_envs, agents=3)
    rng = np.random.default_rng(7)
    sets = rng.integers(0, 5, size=(16, num_envs, 3)).astype(np.int64)
    steps, cpu, wall, k = 0, 0.0, 0.0, 0
    while cpu < seconds:
        env.reset(seed=1 if k == 0 else None)
        ended = np.zeros(num_envs, dtype=bool)
        c0, w0 = time.process_time(), time.perf_counter()
        for t in range(env.horizon):
            _, _, term, trunc, _ = env.step(sets[k % 16])
            k += 1
            steps += 1
            ended |= term[:, 0] | trunc[:, 0]
            if ended.all():  # every copy's episode is over (terminated early or at H)
                break
        cpu += time.process_time() - c0
        wall += time.perf_counter() - w0
    return steps * num_envs / cpu, steps * num_envs / wall


def cpp_rates(binary):
    out = subprocess.run([binary, "--benchmark_format=json", "--benchmark_filter=BM_CoopNavStep"],
                         capture_output=True, text=True, check=True).stdout
    # items_per_second is by CPU time; scale by cpu_time / real_time for the wall-time rate.
    return {b["name"]: (b["items_per_second"], b["items_per_second"] * b["cpu_time"] / b["real_time"])
            for b in json.loads(out)["benchmarks"]}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cpp", help="path of build/bench/env_step_bench (C++ rates beside)")
    ap.add_argument("--seconds", type=float, default=2.0, help="timed seconds per row")
    args = ap.parse_args()
    rows = [("PettingZoo parallel API (B = 1, dicts)", parallel_rate(args.seconds))]
    for b in (1, 100, 1000):
        rows.append((f"batched numpy API, B = {b}", batched_rate(b, args.seconds)))
    cpp = cpp_rates(args.cpp) if args.cpp else {}
    for name in ("BM_CoopNavStep/n:3/B:10", "BM_CoopNavStep/n:3/B:1000", "BM_CoopNavStepObserve/n:3/B:1000"):
        if name in cpp:
            rows.append((f"C++ {name}", cpp[name]))
    ref = cpp.get("BM_CoopNavStep/n:3/B:1000")  # the same cycled random actions, resets untimed
    head = "| API (cooperative navigation, n = 3) | copy-steps / s (CPU) | copy-steps / s (wall) |"
    print(head + (" CPU rate / C++ BM_CoopNavStep B = 1000 |" if ref else ""))
    print("| --- | ---: | ---: |" + (" ---: |" if ref else ""))
    for name, (cpu, wall) in rows:
        print(f"| {name} | {cpu:,.0f} | {wall:,.0f} |" + (f" {cpu / ref[0]:.2f} |" if ref else ""))

if __name__ == "__main__":
    main()
