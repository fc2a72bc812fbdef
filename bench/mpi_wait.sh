#!/usr/bin/env bash
# The MPI backend's cost against the in-process backend on the same cores (issue 27, item 2):
# n = 3 (3 ranks against the in-process run with THREADS threads) and n = 16 (16 ranks,
# --oversubscribe, against the in-process run), ring topology, paper defaults (B = 10, H = 20).
# Each binary given is measured in turn, in the same window, REPEATS times, the order of the
# binaries alternating from one repeat to the next, so that two builds (before/after) are compared
# under the same background load. Per run: wall seconds per iteration (metrics.csv: wall at the end
# minus wall after the first iteration) and CPU seconds per iteration of every process of the job
# (user + system of the whole job for ITERS iterations minus that for SHORT iterations, over the
# difference, so that start-up and the final evaluation cancel).
# Usage: bench/mpi_wait.sh [ITERS] [REPEATS] BIN[,KEY=VALUE...] ...
#   e.g. bench/mpi_wait.sh 150 3 old/depaint build/depaint build/depaint,comm_spin_seconds=0
#   (KEY=VALUE: --set options of that entry's runs). AGENTS="3 16" (default) picks the team sizes,
#   ITERS16 the iterations at n >= 8 (default ITERS / 5), THREADS the in-process threads (default: nproc).
# Prints one line per run, then a Markdown table: medians over the repeats, and the median of the
# per-repeat ratios mpi / in-process (the two runs of a ratio are seconds apart).
set -euo pipefail
ITERS=${1:-200}
REPEATS=${2:-3}
shift 2 || true
BINS=("$@")
[[ ${#BINS[@]} -gt 0 ]] || BINS=(build/depaint)
SHORT=${SHORT:-10}
THREADS=${THREADS:-$(nproc)}
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
WORK=$(mktemp -d)
trap 'rm -rf "$WORK"' EXIT
SET=(--set eval_episodes=1 --set topology=ring)

cpu_of() {  # cpu seconds (user + sys) of a command and its children
  local t0 t1 me=$BASHPID  # this shell (a command substitution would be another)
  t0=$(awk '{ print $14 + $15 + $16 + $17 }' "/proc/$me/stat")
  "$@" > /dev/null 2>&1 || { echo "failed: $*" >&2; return 1; }
  t1=$(awk '{ print $14 + $15 + $16 + $17 }' "/proc/$me/stat")
  awk -v a="$t0" -v b="$t1" -v hz="$(getconf CLK_TCK)" 'BEGIN { printf "%.4f", (b - a) / hz }'
}
wall_per_iteration() {  # (wall after the last iteration - wall after the first) / (iterations - 1)
  awk -F, -v it="$2" 'NR == 1 { for (i = 1; i <= NF; i++) if ($i == "wall_seconds") w = i }
                          NR == 2 { w0 = $w } END { printf "%.5f", ($w - w0) / (it - 1) }' "$1"
}
run() {  # backend entry n iterations out
  local backend=$1 entry=$2 n=$3 it=$4 out=$5 bin extra=()
  IFS=, read -r -a parts <<< "$entry"
  bin=${parts[0]}
  for kv in "${parts[@]:1}"; do extra+=(--set "$kv"); done
  if [[ $backend == mpi ]]; then
    (cpu_of mpirun --oversubscribe -n "$n" "$bin" train --quiet --no-plot --backend mpi "${SET[@]}" "${extra[@]}" \
      --set agents="$n" --set iterations="$it" --set threads=1 --out "$out")
  else
    (cpu_of "$bin" train --quiet --no-plot "${SET[@]}" "${extra[@]}" --set agents="$n" --set iterations="$it" \
      --set threads="$THREADS" --out "$out")
  fi
}
iters_of() { if (($1 >= 8)); then echo "${ITERS16:-$((ITERS / 5))}"; else echo "$ITERS"; fi; }

echo "# $(date -u +%FT%TZ) $(nproc) cores, load $(cut -d' ' -f1-3 /proc/loadavg); ITERS=$ITERS SHORT=$SHORT THREADS=$THREADS"
echo "# bin repeat n backend wall_s_per_it cpu_s_per_it"
for ((r = 0; r < REPEATS; ++r)); do
  order=("${BINS[@]}")
  if ((r % 2 == 1)); then  # alternate the order of the binaries
    order=()
    for ((b = ${#BINS[@]} - 1; b >= 0; --b)); do order+=("${BINS[b]}"); done
  fi
  for n in ${AGENTS:-3 16}; do
    for bin in "${order[@]}"; do
      b=$(printf '%s\n' "${BINS[@]}" | grep -nxF "$bin" | cut -d: -f1)
      for backend in in_process mpi; do
        out=$WORK/r$r-b$b-$n-$backend
        rm -rf "$out" "$out-short"
        it=$(iters_of "$n")
        c_long=$(run $backend "$bin" "$n" "$it" "$out")
        c_short=$(run $backend "$bin" "$n" "$SHORT" "$out-short")
        w=$(wall_per_iteration "$out/metrics.csv" "$it")
        c=$(awk -v a="$c_long" -v b="$c_short" -v d=$((it - SHORT)) 'BEGIN { printf "%.5f", (a - b) / d }')
        echo "$b $r $n $backend $w $c" | tee -a "$WORK/runs.txt"
      done
    done
  done
done

echo
echo "| binary | n | in-process wall ms/it | mpi wall ms/it | wall ratio | in-process CPU ms/it | mpi CPU ms/it | CPU ratio |"
echo "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"
median() { sort -g | awk '{ v[NR] = $1 } END { printf "%.4f", NR % 2 ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2 }'; }
for ((b = 1; b <= ${#BINS[@]}; ++b)); do
  for n in ${AGENTS:-3 16}; do
    col() { awk -v b="$b" -v n="$n" -v k="$1" -v c="$2" '$1 == b && $3 == n && $4 == k { print $c * 1000 }' "$WORK/runs.txt" | median; }
    ratio() {  # per repeat: mpi / in-process of column $1
      awk -v b="$b" -v n="$n" -v c="$1" '$1 == b && $3 == n { v[$2, $4] = $c; r[$2] = 1 }
        END { for (k in r) print v[k, "mpi"] / v[k, "in_process"] }' "$WORK/runs.txt" | median
    }
    printf '| %s | %d | %.2f | %.2f | %.2fx | %.2f | %.2f | %.2fx |\n' "${BINS[b - 1]}" "$n" "$(col in_process 5)" \
      "$(col mpi 5)" "$(ratio 5)" "$(col in_process 6)" "$(col mpi 6)" "$(ratio 6)"
  done
done
