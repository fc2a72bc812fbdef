#!/usr/bin/env bash
# MPI backend tests, run by CTest: mpi_test.sh DEPAINT MPIEXEC CASE [ARGS].
# Cases: equal N (MPI == in-process, bit for bit), equal_pursuit (the same for predator-prey), audit, fault, mismatch,
# resume_in_process, interrupt (SIGINT / SIGTERM to mpirun), nonfinite (a numerical failure keeps the last good policy).
set -euo pipefail
BIN=$1 MPIEXEC=$2 CASE=$3
shift 3
HERE=$(cd "$(dirname "$0")" && pwd)
CONFIG=$HERE/short.toml
WORK=$(mktemp -d "${TMPDIR:-/tmp}/depaint-mpi-$CASE.XXXXXX")
trap '[[ -n ${KEEP_WORK:-} ]] || rm -rf "$WORK"' EXIT
cd "$WORK"
MPIRUN=("$MPIEXEC" --oversubscribe)

fail() { echo "FAIL: $*" >&2; exit 1; }
train_ip() { "$BIN" train --config "$CONFIG" --quiet --no-plot "$@"; }
train_mpi() { local n=$1; shift; "${MPIRUN[@]}" -n "$n" "$BIN" train --config "$CONFIG" --quiet --no-plot --backend mpi "$@"; }
# Floats per agent's local copy: d = n * P (see docs/algorithm.md).
d_of() { local n=$1; echo $((n * (4 * n * 128 + 128 + 128 * 64 + 64 + 64 * 5 + 5))); }
# metrics.csv without wall_seconds (the only column allowed to differ).
metrics_sans_wall() {
  awk -F, 'NR == 1 { for (i = 1; i <= NF; i++) if ($i == "wall_seconds") w = i }
           { s = ""; for (i = 1; i <= NF; i++) if (i != w) s = s (s == "" ? "" : ",") $i; print s }' "$1"
}
same_metrics() { cmp <(metrics_sans_wall "$1") <(metrics_sans_wall "$2") || fail "metrics differ: $1 $2"; }
# policy.bin: the parameters byte for byte; the header may differ only in the recorded backend.
same_policy_payload() {
  cmp <(tail -n +3 "$1") <(tail -n +3 "$2") || fail "policy parameters differ: $1 $2"
  cmp <(head -n 2 "$1" | sed 's/backend = \\"[a-z_]*\\"/backend/') <(head -n 2 "$2" | sed 's/backend = \\"[a-z_]*\\"/backend/') \
    || fail "policy headers differ beyond the backend: $1 $2"
}
neighbours_ring() { local n=$1 i=$2; printf '%s\n' $(((i + n - 1) % n)) $(((i + 1) % n)) | sort -un; }

credit=()  # equal_own: the credit option of its runs
case $CASE in
  equal_lossy)
    # The link model (lost, late messages, stragglers, edges down) on 3 ranks equals the in-process run.
    n=$1
    link=(--set agents="$n" --set iterations=12 --set link_drop_rate=0.3 --set link_delay=2 --set straggler_rate=0.1
          --set edge_down_rate=0.1 --set seed=4)
    train_ip "${link[@]}" --out ip > ip.log 2>&1 || { cat ip.log; fail "in-process run"; }
    train_mpi "$n" "${link[@]}" --out mpi > mpi.log 2>&1 || { cat mpi.log; fail "mpi run"; }
    same_metrics ip/metrics.csv mpi/metrics.csv
    same_policy_payload ip/policy.bin mpi/policy.bin
    echo "ok: $n ranks with lost and late messages equal the in-process run"
    ;;

  async)
    # Asynchronous mode, 3 ranks, small budget: runs, and learns (each rank's own objective, last 50
    # iterations against the first 50, must improve by more than 3; measured 4.2 to 6.2 at seed 3). Then again with injected loss, and with loss and delay.
    n=3
    run_async() {  # learn(1|0), out, extra args
      local learn=$1 out=$2; shift 2
      "${MPIRUN[@]}" -n $n "$BIN" train --quiet --no-plot --backend mpi --private-metrics --set iterations=800 \
        --set threads=1 --set eval_episodes=20 --set mpi_mode=async --set seed=3 --out "$out" "$@" > "$out.log" 2>&1 \
        || { cat "$out.log"; fail "async run $out"; }
      [[ -f $out/policy.bin ]] || fail "no policy.bin in $out"
      grep -q "async, 0 neighbours dropped" "$out.log" || { grep "# rank\|warning" "$out.log"; fail "a neighbour was dropped in $out"; }
      /usr/bin/python3 - "$out" $n "$learn" <<'PY' || fail "async run $out did not learn"
import csv, sys
out, n, learn = sys.argv[1], int(sys.argv[2]), sys.argv[3] == "1"
gain = []
for r in range(n):
    rows = list(csv.DictReader(open(f"{out}/metrics.rank{r}.csv")))
    obj = [float(x["objective_return"]) for x in rows]
    gain.append(sum(obj[-50:]) / 50 - sum(obj[:50]) / 50)
print(out, "objective gain per rank (last 50 - first 50):", " ".join(f"{g:.2f}" for g in gain))
sys.exit(0 if not learn or min(gain) > 3 else 1)
PY
    }
    run_async 1 plain
    run_async 1 lossy --set link_drop_rate=0.1
    # Late messages (100 ms at the sender): must complete; the gain is printed.
    run_async 0 late --set link_drop_rate=0.1 --set link_delay_seconds=0.1
    echo "ok: async mode runs and learns on 3 ranks, with and without injected loss and delay"
    ;;

  async_typed)
    # Issue 28: async as typed (no --private-metrics) runs, each rank writing its own metrics; a rank 0
    # that is slow at the end (paused 12 s, timeout 4 s) no longer makes the others abort the job;
    # checkpoints, which async cannot resume, are refused naming the keys.
    n=3
    DEPAINT_TEST_PAUSE_AT_ITERATION=30 DEPAINT_TEST_PAUSE_SECONDS=12 DEPAINT_TEST_FAULT_RANK=0 \
      "${MPIRUN[@]}" -n $n "$BIN" train --quiet --no-plot --backend mpi --set iterations=30 --set threads=1 \
      --set batch=2 --set horizon=5 --set eval_episodes=2 --set mpi_mode=async --set comm_timeout_seconds=4 \
      --out typed > typed.log 2>&1 || { cat typed.log; fail "async without --private-metrics, slow rank 0"; }
    grep -q "each rank writes its own metrics" typed.log || { cat typed.log; fail "no notice about the rank files"; }
    for r in 0 1 2; do
      [[ $(wc -l < "typed/metrics.rank$r.csv") == 32 ]] || { cat typed.log; fail "rank $r: not 30 iterations"; }
    done
    [[ -f typed/policy.bin ]] || { cat typed.log; fail "no policy.bin"; }
    if "${MPIRUN[@]}" -n $n "$BIN" train --quiet --no-plot --backend mpi --set mpi_mode=async --set checkpoint_every=5 \
      --out ck > ck.log 2>&1; then
      fail "async with checkpoint_every ran"
    fi
    grep -q "checkpoint_every, mpi_mode" ck.log || { cat ck.log; fail "no error naming checkpoint_every and mpi_mode"; }
    echo "ok: async runs as typed, survives a slow rank 0 and refuses checkpoints it cannot resume"
    ;;

  async_kill)
    # Async: rank 2 is killed (SIGKILL, test hook) at iteration 60 of 300. Open MPI 4.1's mpirun
    # would end the job at once; with --enable-recovery it lets the others run on. They must drop
    # rank 2 after the 5 s timeout, finish every iteration, write their outputs, and end well
    # within a minute (no hang). The exit code of mpirun is whatever Open MPI makes of the killed
    # rank (non-zero).
    n=3
    start=$(date +%s)
    set +e
    DEPAINT_TEST_KILL_AT_ITERATION=60 DEPAINT_TEST_FAULT_RANK=2 "${MPIRUN[@]}" --enable-recovery -n $n "$BIN" train \
      --quiet --no-plot --backend mpi --private-metrics --set iterations=300 --set threads=1 --set eval_episodes=4 \
      --set mpi_mode=async --set comm_timeout_seconds=5 --set seed=3 --out killed > killed.log 2>&1
    rc=$?
    set -e
    took=$(($(date +%s) - start))
    echo "killed rank: mpirun exit $rc after $took s"
    [[ $took -le 60 ]] || { cat killed.log; fail "the job took $took s"; }
    for r in 0 1; do
      grep -qE "warning: rank $r: no (tracking|parameters) message newer than iteration [0-9]+ from neighbour 2 for 5 s" \
        killed.log || { cat killed.log; fail "rank $r did not report dropping rank 2"; }
      grep -q "# rank $r: async, 1 neighbours dropped" killed.log || { cat killed.log; fail "rank $r: drop not counted"; }
      [[ $(wc -l < "killed/metrics.rank$r.csv") == 302 ]] || { cat killed.log; fail "rank $r did not finish 300 iterations"; }
    done
    grep -q "warning: rank 0: no final policy from rank 2" killed.log || { cat killed.log; fail "rank 0 did not report the missing policy"; }
    [[ -f killed/policy.bin ]] || { cat killed.log; fail "no policy.bin"; }
    echo "ok: async survives a killed rank: the others drop it, finish and write their outputs"
    ;;

  recovery)
    # Under `mpirun --enable-recovery` Open MPI 4.1.4's mpirun exits 0 even after MPI_Abort (measured),
    # so a rank that aborts must leave failed.rank<r>.txt naming the error, and rank 0 warns at the
    # start. Rank 2 hangs at iteration 3 (test hook); its neighbours time out after 5 s and abort.
    SET=(--set iterations=8 --set checkpoint_every=2 --set comm_timeout_seconds=5)
    set +e
    DEPAINT_TEST_HANG_AT_ITERATION=3 DEPAINT_TEST_FAULT_RANK=2 timeout 100 "${MPIRUN[@]}" --enable-recovery -n 3 "$BIN" \
      train --config "$CONFIG" --quiet --no-plot --backend mpi "${SET[@]}" --out hung > hung.log 2>&1
    rc=$?
    set -e
    echo "aborted run under --enable-recovery: mpirun exit $rc"
    [[ $rc != 124 ]] || { cat hung.log; fail "the job did not end within 100 s"; }
    grep -q "warning: mpirun --enable-recovery: mpirun will exit with 0 even if this run fails" hung.log \
      || { cat hung.log; fail "no warning at the start"; }
    records=$(ls hung/failed.rank*.txt 2> /dev/null | wc -l)
    [[ $records -ge 1 ]] || { ls hung; cat hung.log; fail "no failed.rank<r>.txt in the run folder"; }
    grep -qh "no message from neighbour 2 for 5 s" hung/failed.rank*.txt || { cat hung/failed.rank*.txt; fail "the record does not name the error"; }
    [[ ! -e hung/summary.json ]] || fail "an aborted run wrote summary.json"
    # A resume supersedes the failure: it completes and the records are gone.
    train_mpi 3 "${SET[@]}" --resume hung > resumed.log 2>&1 || { cat resumed.log; fail "resume"; }
    [[ -z $(ls hung/failed.rank*.txt 2> /dev/null) ]] || fail "the resumed run left the old failure records"
    [[ -f hung/summary.json ]] || fail "the resumed run wrote no summary.json"
    echo "ok: an abort under --enable-recovery leaves $records failure record(s) naming the error; a resume removes them"
    ;;

  equal_own)
    # depaint.credit = "own" (each rank computes its own member's block only): the same checks.
    credit=(--set depaint.credit=own)
    ;&
  equal)
    n=$1
    train_ip --set agents="$n" "${credit[@]}" --out ip > ip.log 2>&1 || { cat ip.log; fail "in-process run"; }
    train_mpi "$n" --set agents="$n" "${credit[@]}" --out mpi > mpi.log 2>&1 || { cat mpi.log; fail "mpi run"; }
    same_metrics ip/metrics.csv mpi/metrics.csv
    same_policy_payload ip/policy.bin mpi/policy.bin
    # Rank 0 alone writes the team outputs; the others write nothing here.
    [[ $(ls mpi | sort | tr '\n' ' ') == "config.toml metrics.csv policy.bin summary.json " ]] || fail "unexpected files: $(ls mpi)"
    # Floats sent per agent per iteration, measured: 2 rounds x degree (2: ring, and the triangle at n = 3) x (d + 1).
    d=$(d_of "$n")
    expect=$((2 * 2 * (d + 1)))
    grep -q "($expect per iteration)" mpi.log || { grep "# rank" mpi.log; fail "floats per iteration != $expect"; }
    echo "ok: $n ranks equal the in-process run${credit[*]:+ (${credit[*]})}; $expect floats per agent per iteration"
    ;;

  equal_pursuit)
    # Predator-prey with scripted prey and the pursuit options: 3 learning predators.
    pp=(--set name=predator_prey --set predators=3 --set prey=2 --set scripted_prey=true
        --set scripted_prey_inset=0.3 --set pursuit_shaping=1 --set eta1=0.001 --set lambda_max=0.5)
    train_ip "${pp[@]}" --out ip > ip.log 2>&1 || { cat ip.log; fail "in-process run"; }
    train_mpi 3 "${pp[@]}" --out mpi > mpi.log 2>&1 || { cat mpi.log; fail "mpi run"; }
    head -1 mpi/metrics.csv | grep -q capture_rate || fail "no capture_rate column"
    same_metrics ip/metrics.csv mpi/metrics.csv
    same_policy_payload ip/policy.bin mpi/policy.bin
    echo "ok: predator-prey pursuit, 3 ranks equal the in-process run"
    ;;

  audit)
    # Ring of 5, shared dual: every learning message is d+1 floats, to a ring neighbour, two rounds an iteration.
    n=5 T=5
    d=$(d_of $n)
    train_mpi $n --set agents=$n --out run --audit audit > run.log 2>&1 || { cat run.log; fail "mpi run"; }
    check_rank() {  # rank, expected length, neighbours..., allowed extra kinds in $EXTRA
      local i=$1 len=$2
      shift 2
      local file=audit/rank$i.txt
      [[ -f $file ]] || fail "no audit file $file"
      # Nothing but the spec's rounds and the two logging/output kinds.
      local bad
      bad=$(grep -v '^#' "$file" | awk -v extra="$EXTRA" '$2 != "tracking" && $2 != "parameters" && index(" " extra " ", " " $2 " ") == 0' | head -3 || true)
      [[ -z $bad ]] || fail "rank $i sent a message of a kind outside the spec: $bad"
      # Learning messages: only to graph neighbours, only this length, T+1 of each round to each neighbour.
      bad=$(grep -E ' (tracking|parameters) ' "$file" | awk -v len="$len" -v nb=" $* " '$3 != len || index(nb, " " $1 " ") == 0' | head -3 || true)
      [[ -z $bad ]] || fail "rank $i: learning message to a non-neighbour or of the wrong length: $bad"
      for j in "$@"; do
        for round in tracking parameters; do
          local c
          c=$(grep -c "^$j $round $len\$" "$file" || true)
          [[ $c -eq $((T + 1)) ]] || fail "rank $i sent $c $round messages to $j, expected $((T + 1))"
        done
      done
      # Logging and output go to rank 0 only, and rank 0 sends none of them.
      bad=$(grep -E ' (logging|final_policy) ' "$file" | awk -v i="$i" '$1 != 0 || i == 0' | head -3 || true)
      [[ -z $bad ]] || fail "rank $i: logging/output message not to rank 0: $bad"
    }
    EXTRA="logging final_policy stop_agreement failure_agreement"
    for i in $(seq 0 $((n - 1))); do check_rank "$i" $((d + 1)) $(neighbours_ring $n "$i"); done
    grep -q ' logging ' audit/rank1.txt || fail "the logging gather was not audited"

    # Private dual and --private-metrics, bipartite graph on 4: length d, no logging gather at all.
    n=4
    d=$(d_of $n)
    train_mpi $n --set agents=$n --set topology=bipartite --set private_dual=true --private-metrics \
      --out private --audit audit_private > private.log 2>&1 || { cat private.log; fail "private mpi run"; }
    rm -rf audit && mv audit_private audit
    EXTRA="final_policy stop_agreement failure_agreement"
    check_rank 0 "$d" 2 3
    check_rank 1 "$d" 2 3
    check_rank 2 "$d" 0 1
    check_rank 3 "$d" 0 1
    for i in 0 1 2 3; do
      [[ -f private/metrics.rank$i.csv ]] || fail "no private metrics of rank $i"
      [[ $(wc -l < private/metrics.rank$i.csv) -eq $((T + 2)) ]] || fail "rank $i private metrics: wrong row count"
    done
    [[ ! -e private/metrics.csv ]] || fail "team metrics.csv written in private mode"
    echo "ok: only the spec's payloads to graph neighbours (shared and private dual)"
    ;;

  fault)
    # 3 ranks, checkpoints every 2 iterations, 5 s timeout.
    SET=(--set iterations=8 --set checkpoint_every=2 --set comm_timeout_seconds=5)
    train_mpi 3 "${SET[@]}" --out full > full.log 2>&1 || { cat full.log; fail "uninterrupted run"; }

    # A rank dies after iteration 5: every process must stop, non-zero, well within the timeout.
    start=$(date +%s)
    # (Local ranks inherit mpirun's environment.)
    if DEPAINT_TEST_EXIT_AT_ITERATION=5 DEPAINT_TEST_FAULT_RANK=1 train_mpi 3 "${SET[@]}" --out crashed \
        > crashed.log 2>&1; then fail "a run whose rank died exited 0"; fi
    crash_took=$(($(date +%s) - start))
    [[ $crash_took -le 30 ]] || fail "survivors took $crash_took s to stop"
    # Resume from the latest iteration every rank has (4): the final policy equals the uninterrupted one.
    train_mpi 3 "${SET[@]}" --resume crashed > resumed.log 2>&1 || { cat resumed.log; fail "resume"; }
    grep -q "resumed from the checkpoints of iteration 4" resumed.log || { cat resumed.log; fail "did not resume from 4"; }
    cmp full/policy.bin crashed/policy.bin || fail "resumed policy differs from the uninterrupted run"
    same_metrics full/metrics.csv crashed/metrics.csv

    # A rank hangs: its neighbours report it by name within the timeout and abort the job.
    start=$(date +%s)
    if DEPAINT_TEST_HANG_AT_ITERATION=3 DEPAINT_TEST_FAULT_RANK=2 train_mpi 3 "${SET[@]}" --out hung \
        > hung.log 2>&1; then fail "a run with a hung rank exited 0"; fi
    took=$(($(date +%s) - start))
    grep -qE "error: rank [01]: no message from neighbour 2 for 5 s \(round tracking, iteration 4\)" hung.log \
      || { cat hung.log; fail "no timeout error naming the hung neighbour"; }
    [[ $took -le 30 ]] || fail "hung run took $took s to stop"
    echo "ok: a crash stopped the job in ${crash_took} s; resume is bit-identical; a hang was reported and aborted in ${took} s"
    ;;

  nonfinite)
    # A numerical failure at iteration 1 (eta1 = 1e300 rounds to inf): every rank
    # stops before committing, exit 3, and the last good policy and the metrics
    # are kept, equal to the in-process run's.
    SET=(--set iterations=4 --set depaint.eta1=1e300 --set depaint.primal_clip=0)
    rc=0; train_ip "${SET[@]}" --out ip > ip.log 2>&1 || rc=$?
    [[ $rc -eq 3 ]] || { cat ip.log; fail "in-process non-finite run exited $rc, expected 3"; }
    rc=0; train_mpi 3 "${SET[@]}" --out mpi > mpi.log 2>&1 || rc=$?
    [[ $rc -eq 3 ]] || { cat mpi.log; fail "MPI non-finite run exited $rc, expected 3"; }
    [[ -f mpi/policy.bin ]] || { cat mpi.log; fail "no policy.bin after a numerical failure under MPI"; }
    grep -q "policy parameters theta" mpi.log || { cat mpi.log; fail "the error does not name the quantity"; }
    [[ $(grep -c "saved the last good policy" mpi.log) -eq 1 ]] || { cat mpi.log; fail "rank 0 alone should report"; }
    same_policy_payload ip/policy.bin mpi/policy.bin
    same_metrics ip/metrics.csv mpi/metrics.csv
    echo "ok: a non-finite update under MPI stops every rank with exit 3 and keeps the in-process run's last good policy"
    ;;

  mismatch)
    # Issue 28: ranks started with different configs (MPMD: rank 0 one seed, ranks 1-2 another) are
    # refused before anything runs, naming the key; so is a different task size per rank.
    if "${MPIRUN[@]}" -n 1 "$BIN" train --config "$CONFIG" --quiet --no-plot --backend mpi --set seed=1 --out cfg : \
      -n 2 "$BIN" train --config "$CONFIG" --quiet --no-plot --backend mpi --set seed=2 --out cfg > cfg.log 2>&1; then
      fail "ranks with different seeds exited 0"
    fi
    grep -q "error: backend mpi: rank 1 was started with a different configuration than rank 0 (seed (1 vs 2))" cfg.log \
      || { cat cfg.log; fail "no error naming the differing key"; }
    if "${MPIRUN[@]}" -n 1 "$BIN" train --config "$CONFIG" --quiet --no-plot --backend mpi --set horizon=4 --out cfg : \
      -n 2 "$BIN" train --config "$CONFIG" --quiet --no-plot --backend mpi --out cfg > cfg2.log 2>&1; then
      fail "ranks with different horizons exited 0"
    fi
    grep -q "horizon (4 vs" cfg2.log || { cat cfg2.log; fail "no error naming the horizon"; }
    if train_mpi 2 --out bad > bad.log 2>&1; then fail "2 ranks for 3 agents exited 0"; fi
    c=$(grep -c "error: backend mpi: the job has 2 ranks but the team has 3 agents" bad.log || true)
    [[ $c -eq 1 ]] || { cat bad.log; fail "expected the error once (rank 0), got $c"; }
    [[ ! -e bad ]] || fail "a mismatched job wrote outputs"
    echo "ok: rank-count mismatch is one clear error"
    ;;

  resume_in_process)
    SET=(--set iterations=7 --set checkpoint_every=3)
    train_ip "${SET[@]}" --out full > full.log 2>&1 || { cat full.log; fail "uninterrupted run"; }
    if DEPAINT_TEST_EXIT_AT_ITERATION=5 train_ip "${SET[@]}" --out crashed > crashed.log 2>&1; then
      fail "crash hook did not fire"
    fi
    [[ -f crashed/checkpoints/agent2/iter3.bin && ! -e crashed/checkpoints/agent0/iter6.bin ]] || fail "checkpoints"
    cp -r crashed crashed_for_mpi
    train_ip "${SET[@]}" --resume crashed > resumed.log 2>&1 || { cat resumed.log; fail "resume"; }
    grep -q "resumed from the checkpoints of iteration 3" resumed.log || fail "did not resume from 3"
    cmp full/policy.bin crashed/policy.bin || fail "resumed policy differs from the uninterrupted run"
    same_metrics full/metrics.csv crashed/metrics.csv
    # The checkpoints are backend-neutral: MPI ranks resume what the in-process run saved.
    train_mpi 3 "${SET[@]}" --resume crashed_for_mpi > resumed_mpi.log 2>&1 || { cat resumed_mpi.log; fail "mpi resume"; }
    same_policy_payload full/policy.bin crashed_for_mpi/policy.bin
    # A different configuration is refused.
    if train_ip "${SET[@]}" --set gamma=0.9 --resume crashed > changed.log 2>&1; then fail "resumed with another config"; fi
    grep -q "cannot change on resume: gamma (0.99 vs 0.9)" changed.log || { cat changed.log; fail "unclear config-mismatch error"; }
    echo "ok: in-process resume is bit-identical (and MPI resumes its checkpoints)"
    ;;

  interrupt)
    # Ctrl-C (SIGINT) or SIGTERM to mpirun: Open MPI 4.1's mpirun forwards SIGTERM
    # to every rank, SIGKILLs them odls_base_sigkill_timeout seconds later
    # (default 1) and exits 1 itself whatever the ranks return (docs/mpi.md). The
    # ranks agree to stop after the iteration in progress, say so, and keep
    # metrics.csv and policy.bin. The same signal to the ranks themselves (what
    # a scheduler's scancel --full or `kill -INT -- -PGID` does) ends the job with 130.
    for target in mpirun ranks; do
      for sig in INT TERM; do
        out="run_${target}_$sig"
        ( exec "${MPIRUN[@]}" -n 3 "$BIN" train --config "$CONFIG" --quiet --no-plot --backend mpi \
            --set iterations=1000000 --out "$out" > "$out.log" 2>&1 ) &
        job=$!
        for _ in $(seq 1 600); do  # until a few iterations are on disk (metrics flush every second)
          [[ -f "$out/metrics.csv" ]] && [[ $(wc -l < "$out/metrics.csv") -gt 2 ]] && break
          sleep 0.1
        done
        [[ -f "$out/metrics.csv" ]] || { kill -KILL $job; cat "$out.log"; fail "$out: no metrics.csv before the signal"; }
        if [[ $target == mpirun ]]; then kill -$sig $job; else pkill -$sig -P $job; fi
        rc=0; wait $job || rc=$?
        if [[ $target == mpirun ]]; then
          [[ $rc -ne 0 ]] || { cat "$out.log"; fail "$out: exited 0"; }
        else
          [[ $rc -eq 130 ]] || { cat "$out.log"; fail "$out: exited $rc, expected 130"; }
        fi
        [[ -s "$out/policy.bin" ]] || { cat "$out.log"; fail "$out: no policy.bin"; }
        rows=$(($(wc -l < "$out/metrics.csv") - 1))
        [[ $rows -ge 2 ]] || fail "$out: metrics.csv has $rows rows"
        grep -q "# interrupted: stopping after iteration" "$out.log" || { cat "$out.log"; fail "$out: no message"; }
        "$BIN" eval --policy "$out/policy.bin" --episodes 2 > /dev/null || fail "$out: the kept policy does not evaluate"
        echo "ok: SIG$sig to $target: exit $rc after $rows iterations, policy.bin and metrics.csv kept"
      done
    done
    ;;

  safe_dec_pg_equal)
    # algorithm = "safe_dec_pg" on N ranks equals the in-process run, and sends what DePAint's shared
    # dual sends: 2 rounds x degree x (d + 1) floats per agent per iteration (x and y, then theta and lambda).
    n=$1
    CONFIG=$HERE/short_safe_dec_pg.toml
    train_ip --set agents="$n" --set checkpoint_every=2 --out ip > ip.log 2>&1 || { cat ip.log; fail "in-process run"; }
    train_mpi "$n" --set agents="$n" --set checkpoint_every=2 --out mpi > mpi.log 2>&1 || { cat mpi.log; fail "mpi run"; }
    grep -q 'algorithm = \\"safe_dec_pg\\"' mpi/policy.bin || { head -2 mpi/policy.bin; fail "not a safe_dec_pg policy"; }
    same_metrics ip/metrics.csv mpi/metrics.csv
    same_policy_payload ip/policy.bin mpi/policy.bin
    d=$(d_of "$n")
    expect=$((2 * 2 * (d + 1)))
    grep -q "($expect per iteration)" mpi.log || { grep "# rank" mpi.log; fail "floats per iteration != $expect"; }
    # A shorter MPI run resumed under MPI from its checkpoints gives the same policy as the uninterrupted run.
    train_mpi "$n" --set agents="$n" --set iterations=3 --set checkpoint_every=2 --out part > part.log 2>&1 \
      || { cat part.log; fail "short mpi run"; }
    train_mpi "$n" --set agents="$n" --set iterations=5 --set checkpoint_every=2 --resume part > resume.log 2>&1 \
      || { cat resume.log; fail "resume"; }
    grep -q "resumed from the checkpoints of iteration 3" resume.log || { cat resume.log; fail "did not resume from 3"; }
    same_policy_payload ip/policy.bin part/policy.bin
    same_metrics ip/metrics.csv part/metrics.csv
    echo "ok: safe_dec_pg on $n ranks equals the in-process run and resumes in-process; $expect floats per agent per iteration"
    ;;

  safe_dec_pg_audit)
    # Ring of 5: every Safe Dec-PG learning message is d+1 floats, to a ring neighbour, two rounds an iteration.
    n=5 T=5
    d=$(d_of $n)
    CONFIG=$HERE/short_safe_dec_pg.toml
    train_mpi $n --set agents=$n --out run --audit audit > run.log 2>&1 || { cat run.log; fail "mpi run"; }
    for i in $(seq 0 $((n - 1))); do
      file=audit/rank$i.txt
      [[ -f $file ]] || fail "no audit file $file"
      bad=$(grep -v '^#' "$file" | awk '$2 != "tracking" && $2 != "parameters" && $2 != "logging" && $2 != "final_policy" && $2 != "stop_agreement" && $2 != "failure_agreement"' | head -3 || true)
      [[ -z $bad ]] || fail "rank $i sent a message of a kind outside the spec: $bad"
      nb=" $(neighbours_ring $n "$i" | tr '\n' ' ')"
      bad=$(grep -E ' (tracking|parameters) ' "$file" | awk -v len=$((d + 1)) -v nb="$nb" '$3 != len || index(nb, " " $1 " ") == 0' | head -3 || true)
      [[ -z $bad ]] || fail "rank $i: learning message to a non-neighbour or of the wrong length: $bad"
      for j in $(neighbours_ring $n "$i"); do
        for round in tracking parameters; do
          c=$(grep -c "^$j $round $((d + 1))\$" "$file" || true)
          [[ $c -eq $((T + 1)) ]] || fail "rank $i sent $c $round messages to $j, expected $((T + 1))"
        done
      done
      bad=$(grep -E ' (logging|final_policy) ' "$file" | awk -v i="$i" '$1 != 0 || i == 0' | head -3 || true)
      [[ -z $bad ]] || fail "rank $i: logging/output message not to rank 0: $bad"
    done
    echo "ok: safe_dec_pg sends only the spec's payloads (d+1 floats) to graph neighbours"
    ;;

  *) fail "unknown case $CASE" ;;
esac
