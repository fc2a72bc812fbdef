#!/usr/bin/python3
"""Table of bench/network_sweep.sh's runs: mean (sd) over seeds per setting, markdown.
Usage: /usr/bin/python3 bench/network_table.py OUTDIR [curve_every]"""
import csv, json, os, statistics, sys

out = sys.argv[1]
every = int(sys.argv[2]) if len(sys.argv) > 2 else 0
order = ["drop0", "drop10", "drop30", "drop50", "drop30_naive", "delay1", "delay5", "n5", "n5_straggler"]
label = {
    "drop0": "reliable (3 agents)", "drop10": "link_drop_rate 0.1", "drop30": "link_drop_rate 0.3",
    "drop50": "link_drop_rate 0.5", "drop30_naive": "link_drop_rate 0.3, lossy_tracking naive",
    "delay1": "link_delay 1", "delay5": "link_delay 5", "n5": "reliable (5 agents)",
    "n5_straggler": "5 agents, agent 0 straggles half its iterations",
}
def ms(v):
    return f"{statistics.mean(v):.2f} ({statistics.stdev(v):.2f})" if len(v) > 1 else f"{v[0]:.2f}"
print("| setting | seeds | objective, first 100 it. | objective, last 100 it. | violation, last 100 it. "
      "| consensus error x 1000, last 100 it. | evaluation objective | evaluation violation | evaluation peak rate |")
print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
curves = {}
for name in order:
    d = os.path.join(out, name)
    if not os.path.isdir(d):
        continue
    f1, l1, lv, ce, eo, ev, ep = [], [], [], [], [], [], []
    for seed in sorted(os.listdir(d)):
        p = os.path.join(d, seed, "summary.json")
        if not os.path.exists(p):
            continue
        s = json.load(open(p))
        f1.append(s["first_window"]["objective_return"]); l1.append(s["last_window"]["objective_return"])
        lv.append(s["last_window"]["constraint_violation"])
        rows = list(csv.DictReader(open(os.path.join(d, seed, "metrics.csv"))))
        ce.append(1000 * statistics.mean(float(r["consensus_error"]) for r in rows[-100:]))
        e = s["evaluation"]
        eo.append(e["objective_return"]); ev.append(e["constraint_violation"]); ep.append(e["peak_violation_rate"])
        if every:
            obj = [float(r["objective_return"]) for r in rows]
            curves.setdefault(name, []).append([statistics.mean(obj[i:i + every]) for i in range(0, len(obj) - every + 1, every)])
    if not f1:
        continue
    print(f"| {label[name]} | {len(f1)} | {ms(f1)} | {ms(l1)} | {ms(lv)} | {ms(ce)} | {ms(eo)} | {ms(ev)} | {ms(ep)} |")
if every:
    print()
    names = [n for n in order if n in curves]
    print(f"Learning curves: team objective, mean over seeds of {every}-iteration windows")
    print()
    print("| window | " + " | ".join(label[n] for n in names) + " |")
    print("| --- |" + " --- |" * len(names))
    k = min(len(c[0]) for c in curves.values())
    for i in range(k):
        vals = [statistics.mean(c[i] for c in curves[n]) for n in names]
        print(f"| {i * every}-{(i + 1) * every - 1} | " + " | ".join(f"{v:.1f}" for v in vals) + " |")
