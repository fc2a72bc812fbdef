#!/usr/bin/env bash
# Seeded-run digests for refactors that must not move a number (docs/testing.md).
#   bash scripts/golden.sh BIN OUT        runs the set with the depaint binary BIN into OUT
#                                         and writes OUT/digests.txt, one line per artifact
#   diff OLD/digests.txt NEW/digests.txt  the check: no line may differ
# Digests skip what may change run to run: metrics.csv's wall_seconds column,
# build records, the config text a rollout header embeds; policy.bin is compared by payload.
set -euo pipefail
BIN=$(realpath "$1")
OUT=$2
ROOT=$(cd "$(dirname "$0")/.." && pwd)
rm -rf "$OUT" && mkdir -p "$OUT"  # a scratch folder of this script
OUT=$(realpath "$OUT")
cd "$ROOT"
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
S="--quiet --no-plot --force"
run() {  # name, then train arguments
  local name=$1
  shift
  "$BIN" train $S --out "$OUT/$name" "$@" > "$OUT/$name.log" 2>&1 || { echo "golden: $name failed" >&2; cat "$OUT/$name.log" >&2; exit 1; }
}
run coop --set iterations=60 --set seed=3
# batch=40, observe_velocity=false: the file's settings before its [team_size.3] batch and its velocities
# (issue 24), so the digest stays comparable.
run coop_best --config configs/cooperative_navigation_best.toml --set iterations=40 --set seed=1 --set batch=40 --set env.observe_velocity=false
run pursuit --config configs/predator_prey_pursuit_3v2.toml --set iterations=40 --set seed=1
run pp3v2 --config configs/predator_prey_3v2.toml --set iterations=40 --set seed=2
run cmix --set algorithm=cmix --set iterations=40 --set seed=2
run cmix_pp --config configs/predator_prey_3v2.toml --set algorithm=cmix --set iterations=30 --set seed=4
run lossy --set iterations=40 --set seed=6 --set link_drop_rate=0.3 --set link_delay=2
run ckpt --set iterations=20 --set seed=7 --set checkpoint_every=5
"$BIN" train $S --resume "$OUT/ckpt" --set iterations=40 > "$OUT/ckpt_resume.log" 2>&1
if command -v mpirun > /dev/null; then
  rm -rf "$OUT/mpi"
  mpirun --oversubscribe -n 3 "$BIN" train --backend mpi --quiet --no-plot --set iterations=30 --set seed=5 \
    --out "$OUT/mpi" > "$OUT/mpi.log" 2>&1
fi
"$BIN" eval --policy "$OUT/coop/policy.bin" --episodes 50 --seed 9 --json > "$OUT/eval_coop.json"
"$BIN" eval --policy "$OUT/pursuit/policy.bin" --episodes 50 --seed 9 --json > "$OUT/eval_pursuit.json"
"$BIN" eval --policy "$OUT/cmix/policy.bin" --episodes 50 --seed 9 --json > "$OUT/eval_cmix.json"
"$BIN" eval --controller landmark --config configs/default.toml --episodes 50 --seed 9 --json > "$OUT/eval_landmark.json"
"$BIN" rollout --policy "$OUT/coop/policy.bin" --seed 1 --out "$OUT/coop_rollout.jsonl" > /dev/null
"$BIN" rollout --policy "$OUT/pursuit/policy.bin" --seed 1 --out "$OUT/pursuit_rollout.jsonl" > /dev/null
"$BIN" rollout --random --config configs/default.toml --seed 1 --out "$OUT/random_rollout.jsonl" > /dev/null
python3 - "$OUT" > "$OUT/digests.txt" << 'EOF'
import hashlib, json, pathlib, re, sys
out = pathlib.Path(sys.argv[1])
def h(b): return hashlib.sha256(b.replace(str(out).encode(), b"OUT")).hexdigest()[:16]  # paths differ per OUT
def strip_build(obj):  # build records (summary.json's "depaint", rollouts' "build"), clocks, embedded config text
    if isinstance(obj, dict):
        return {k: strip_build(v) for k, v in obj.items()
                if k not in ("build", "wall_seconds", "seconds", "config") and not (k == "depaint" and isinstance(v, dict))}
    if isinstance(obj, list):
        return [strip_build(v) for v in obj]
    return obj
for run in sorted(p for p in out.iterdir() if p.is_dir()):
    m = run / "metrics.csv"
    if m.exists():
        rows = [l.split(",") for l in m.read_text().splitlines()]
        c = rows[0].index("wall_seconds")
        print(run.name, "metrics", h("\n".join(",".join(r[:c] + r[c + 1:]) for r in rows).encode()))
    p = run / "policy.bin"
    if p.exists():
        b = p.read_bytes()
        header_end = b.index(b"\n", b.index(b"\n") + 1) + 1
        print(run.name, "policy", h(b[header_end:]))
    s = run / "summary.json"
    if s.exists():
        print(run.name, "summary", h(json.dumps(strip_build(json.loads(s.read_text())), sort_keys=True).encode()))
for f in sorted(out.glob("eval_*.json")):
    print(f.stem, h(json.dumps(strip_build(json.loads(f.read_text())), sort_keys=True).encode()))
for f in sorted(out.glob("*.jsonl")):
    lines = [json.dumps(strip_build(json.loads(l)), sort_keys=True) for l in f.read_text().splitlines() if l.strip()]
    print(f.stem, h("\n".join(lines).encode()))
EOF
echo "golden: $(wc -l < "$OUT/digests.txt") digests in $OUT/digests.txt"
