#!/usr/bin/env bash
# Unreliable links, measured (docs/mpi.md, docs/results.md): cooperative
# navigation, 5 seeds per setting, ITER iterations (default 1000), one process
# at a time, single-threaded. Usage: bench/network_sweep.sh BIN OUTDIR [ITER]
# Then: /usr/bin/python3 bench/network_table.py OUTDIR
set -euo pipefail
B=$1; O=$2; IT=${3:-1000}
mkdir -p "$O"
run() {  # name seed overrides...
  local name=$1 seed=$2; shift 2
  local out="$O/$name/s$seed"
  [ -f "$out/summary.json" ] && return 0
  local sets=()
  for kv in "$@"; do sets+=(--set "$kv"); done
  nice "$B" train --out "$out" --force --quiet --no-plot --set iterations="$IT" --set seed="$seed" --set threads=1 \
    --set eval_episodes=100 "${sets[@]}" > "$O/$name.s$seed.log" 2>&1
}
for s in 1 2 3 4 5; do
  run drop0 $s
  run drop10 $s link_drop_rate=0.1
  run drop30 $s link_drop_rate=0.3
  run drop50 $s link_drop_rate=0.5
  run drop30_naive $s link_drop_rate=0.3 lossy_tracking=naive
  run delay1 $s link_delay=1
  run delay5 $s link_delay=5
  run n5 $s agents=5
  run n5_straggler $s agents=5 straggler_rate=0.5 straggler_count=1
done
