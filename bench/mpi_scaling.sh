#!/usr/bin/env bash
# Iteration time of the MPI backend (one rank per agent) beside the in-process
# backend, ring topology, n = 2..8 agents, and the learning floats each agent
# sent per iteration against the spec's count 2 * degree * (d + 1).
# Usage: bench/mpi_scaling.sh [DEPAINT_BIN] [ITERATIONS]   (prints a Markdown table)
# AGENTS="3 5 8 12 16" bench/mpi_scaling.sh ... picks the team sizes (default 2..8).
set -euo pipefail
BIN=${1:-build/depaint}
ITERS=${2:-20}
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
WORK=$(mktemp -d)
trap 'rm -rf "$WORK"' EXIT
cores=$(nproc)
# Paper defaults (B = 10, H = 20) apart from the iteration count; no final evaluation to speak of.
SET=(--set iterations="$ITERS" --set eval_episodes=1 --set topology=ring)
per_iteration() {  # seconds per iteration from metrics.csv: (wall at the end - wall after initialisation) / ITERS
  awk -F, -v it="$ITERS" 'NR == 2 { w0 = $9 } END { printf "%.4f", ($9 - w0) / it }' "$1"
}
echo "| agents | ranks per core | in-process s/it (threads = $cores) | in-process s/it (threads = 1) | mpi s/it | floats/agent/it measured | spec 2*deg*(d+1) |"
echo "| --- | --- | --- | --- | --- | --- | --- |"
for n in ${AGENTS:-2 3 4 5 6 7 8}; do
  "$BIN" train --quiet --no-plot "${SET[@]}" --set agents="$n" --out "$WORK/ip$n" > /dev/null
  "$BIN" train --quiet --no-plot "${SET[@]}" --set agents="$n" --set threads=1 --out "$WORK/ip1_$n" > /dev/null
  mpirun --oversubscribe -n "$n" "$BIN" train --quiet --no-plot --backend mpi "${SET[@]}" --set agents="$n" \
    --out "$WORK/mpi$n" > "$WORK/mpi$n.log"
  d=$((n * (4 * n * 128 + 128 + 128 * 64 + 64 + 64 * 5 + 5)))
  deg=$((n == 2 ? 1 : 2))
  measured=$(grep "# rank 0:" "$WORK/mpi$n.log" | sed 's/.*(\([0-9]*\) per iteration).*/\1/')
  printf '| %d | %s | %s | %s | %s | %s | %d |\n' "$n" "$(awk -v n="$n" -v c="$cores" 'BEGIN { printf "%.1f", n / c }')" \
    "$(per_iteration "$WORK/ip$n/metrics.csv")" "$(per_iteration "$WORK/ip1_$n/metrics.csv")" \
    "$(per_iteration "$WORK/mpi$n/metrics.csv")" "$measured" \
    $((2 * deg * (d + 1)))
done
