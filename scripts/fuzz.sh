#!/usr/bin/env bash
# scripts/fuzz.sh SECONDS [HARNESS...]: builds the libFuzzer harnesses (clang,
# -fsanitize=fuzzer,address,undefined) into build-fuzz/ (or $VOLSEG_FUZZ_BUILD_DIR)
# and runs each for SECONDS under `nice -n $VOLSEG_FUZZ_NICE` (19 by default), one after the other (all of them
# when none is named). Each run starts from fuzz/corpus/<harness>/ and adds
# what it finds to build-fuzz/corpus/<harness>/ (merge new inputs into the saved
# corpus with `fuzz.sh merge`); a crash is written to fuzz/crashes/<harness>/,
# where the fuzz_<harness> ctest replays it. Logs: build-fuzz/logs/<harness>.log,
# whose last "#N ... exec/s" line is the run's count and speed. Each harness's
# run appends one line to the ledger fuzz/results.tsv (date, commit, harness,
# executions, seconds, CPU seconds, exec/s, cov, processes, new crash files;
# commit it). CPU seconds (the fuzzers' user + system time) measure the cost of
# an execution whatever the machine's load; `totals` uses them to estimate the
# CPU time each harness still needs.
#   VOLSEG_FUZZ_JOBS=N   fuzzing processes at once (default 1)
#   VOLSEG_FUZZ_NICE=N   the fuzzers' niceness (default 19). Where the kernel groups tasks by
#                        session (/proc/sys/kernel/sched_autogroup_enabled = 1) a niceness
#                        acts only inside the session: to keep a core for fuzzing on a busy
#                        machine, root also sets the session's, `echo -10 >/proc/$$/autogroup`.
#   VOLSEG_FUZZ_LEDGER=F the ledger (default fuzz/results.tsv; /dev/null: none)
#   scripts/fuzz.sh merge [HARNESS...]   minimise build-fuzz/corpus into fuzz/corpus
#   scripts/fuzz.sh totals               the ledger summed per harness (no build)
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
BUILD_DIR=${VOLSEG_FUZZ_BUILD_DIR:-build-fuzz}
ALL=(read_obj read_ply_ascii read_ply_binary read_off read_stl_ascii read_stl_binary read_3mf
     read_draco validate submit_upload rest_request)

LEDGER=${VOLSEG_FUZZ_LEDGER:-fuzz/results.tsv}
NICE=${VOLSEG_FUZZ_NICE:-19}
GOAL=10000000  # executions per harness, summed over the ledger (issue 23)

usage() { echo "usage: scripts/fuzz.sh SECONDS|merge|totals [HARNESS...]" >&2; exit 2; }
[ $# -ge 1 ] || usage
MODE=$1; shift
if [ "$MODE" != merge ] && [ "$MODE" != totals ] && ! [[ "$MODE" =~ ^[0-9]+$ ]]; then usage; fi

# The ledger summed per harness: runs, executions, seconds, the last cov, the
# CPU microseconds per execution (over the rows that measured CPU time) and
# whether the executions reach GOAL, else the CPU time still needed at that cost.
totals() {
  awk -F'\t' -v goal="$GOAL" '
    NR == 1 || /^#/ { next }
    { if (!($3 in n)) order[k++] = $3; n[$3] += $4; s[$3] += $5; r[$3]++; if ($8 != "?") cov[$3] = $8
      if ($6 != "?" && $6 > 0) { cn[$3] += $4; cs[$3] += $6 } }
    END {
      printf "%-16s %5s %14s %8s %6s %9s  %s\n", "harness", "runs", "executions", "seconds", "cov",
             "us/exec", "goal (" goal ")"
      for (i = 0; i < k; i++) { h = order[i]
        us = cn[h] > 0 ? 1e6 * cs[h] / cn[h] : 0
        left = n[h] >= goal ? "reached" : sprintf("%.1f%%", 100 * n[h] / goal)
        if (n[h] < goal && us > 0) left = left sprintf(", %.1f CPU hours to go", (goal - n[h]) * us / 3.6e9)
        printf "%-16s %5d %14d %8d %6s %9s  %s\n", h, r[h], n[h], s[h], cov[h], \
               (us > 0 ? sprintf("%.0f", us) : "?"), left }
    }' "$LEDGER"
}
if [ "$MODE" = totals ]; then totals; exit 0; fi
HARNESSES=("$@")
[ ${#HARNESSES[@]} -gt 0 ] || HARNESSES=("${ALL[@]}")

cmake -S . -B "$BUILD_DIR" -G Ninja -DVOLSEG_FUZZ=ON -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ >/dev/null
targets=()
for h in "${HARNESSES[@]}"; do targets+=("fuzz_$h"); done
nice -n 19 ninja -C "$BUILD_DIR" -j "${VOLSEG_JOBS:-2}" "${targets[@]}"

# Per harness: the largest input (bytes), and libFuzzer's memory limits: no
# single allocation above -malloc_limit_mb, RSS below -rss_limit_mb.
max_len() {
  case $1 in
    read_3mf|read_draco|submit_upload) echo 65536 ;;
    validate|rest_request) echo 4096 ;;
    *) echo 16384 ;;
  esac
}

# lib3mf's known per-read leak (fuzz/lsan.supp) is not ours to report.
export LSAN_OPTIONS="suppressions=$ROOT/fuzz/lsan.supp:print_suppressions=0"

mkdir -p "$BUILD_DIR/logs"
if [ "$MODE" = merge ]; then
  for h in "${HARNESSES[@]}"; do
    mkdir -p "fuzz/corpus/$h" "$BUILD_DIR/corpus/$h"
    nice -n 19 "$BUILD_DIR/fuzz/fuzz_$h" -merge=1 -max_len="$(max_len "$h")" \
      "fuzz/corpus/$h" "$BUILD_DIR/corpus/$h" >"$BUILD_DIR/logs/$h.merge.log" 2>&1
    echo "$h: $(ls "fuzz/corpus/$h" | wc -l) files, $(du -sk "fuzz/corpus/$h" | cut -f1) KB"
  done
  exit 0
fi

run_one() {
  local h=$1 log=$BUILD_DIR/logs/$1.log
  mkdir -p "$BUILD_DIR/corpus/$h" "fuzz/crashes/$h"
  : >"$log"
  local before; before=$(ls "fuzz/crashes/$h" | wc -l)
  # One libFuzzer process at a time until SECONDS are up: a crash or an OOM ends
  # a process (its input saved in fuzz/crashes/<harness>/), the next goes on
  # from the grown corpus. -timeout is generous: at nice 19 on a busy machine a
  # 2 ms input once waited 10 s for the CPU.
  local deadline=$((SECONDS + MODE)) execs=0 runs=0 left n
  while left=$((deadline - SECONDS)); [ "$left" -gt 0 ] && [ "$runs" -lt 50 ]; do
    nice -n "$NICE" "$BUILD_DIR/fuzz/fuzz_$h" "$BUILD_DIR/corpus/$h" "fuzz/corpus/$h" \
      -max_total_time="$left" -max_len="$(max_len "$h")" -timeout=60 \
      -rss_limit_mb=2048 -malloc_limit_mb=256 -print_final_stats=1 -print_funcs=0 \
      -artifact_prefix="$ROOT/fuzz/crashes/$h/" >"$log.part" 2>&1 || true
    # The final stats, or (killed by a signal) the last status line.
    n=$(grep -E '^stat::number_of_executed_units' "$log.part" | awk '{print $2}')
    [ -n "$n" ] || n=$(grep -oE '^#[0-9]+' "$log.part" | tail -1 | tr -d '#')
    cat "$log.part" >>"$log" && rm -f "$log.part"
    execs=$((execs + ${n:-0})); runs=$((runs + 1))
    echo "fuzz.sh: process $runs ended, $execs executions so far" >>"$log"
  done
  local cov speed cpu
  # CPU seconds of this subshell's children, the fuzzer processes (`times` in
  # this shell: a command substitution would be a new process, without them).
  times >"$log.times"
  cpu=$(awk 'NR == 2 { split($1, u, /[ms]/); split($2, s, /[ms]/)
                       printf "%.1f", 60 * u[1] + u[2] + 60 * s[1] + s[2] }' "$log.times")
  rm -f "$log.times"
  cov=$(grep -oE 'cov: [0-9]+' "$log" | tail -1 | awk '{print $2}')
  speed=$((execs / (MODE > 0 ? MODE : 1)))
  local crashes; crashes=$(($(ls "fuzz/crashes/$h" | wc -l) - before))
  echo "$h: $execs executions in ${MODE} s ($speed exec/s), cov ${cov:-?}, $runs processes," \
       "new crash files: $crashes"
  # One line per run, written at once (O_APPEND): parallel jobs do not interleave.
  printf '%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\n' "$(date -u +%Y-%m-%dT%H:%MZ)" "$COMMIT" "$h" \
    "$execs" "$MODE" "$cpu" "$speed" "${cov:-?}" "$runs" "$crashes" "fuzz.sh, load ${LOAD_AT_START}, nice ${NICE}" >>"$LEDGER"
}

# The commit the binaries were built from; "-dirty" when what they compile
# (core, server, proto, fuzz) differs from it.
COMMIT=$(git rev-parse --short=7 HEAD)
git diff --quiet HEAD -- core server proto fuzz ':!fuzz/results.tsv' ':!fuzz/README.md' || COMMIT="$COMMIT-dirty"
LOAD_AT_START=$(cut -d' ' -f1 /proc/loadavg)
[ -s "$LEDGER" ] || printf 'date\tcommit\tharness\texecutions\tseconds\tcpu_s\texec_per_s\tcov\tprocesses\tnew_crashes\tnote\n' >"$LEDGER"

JOBS=${VOLSEG_FUZZ_JOBS:-1}
for h in "${HARNESSES[@]}"; do
  run_one "$h" &
  while [ "$(jobs -rp | wc -l)" -ge "$JOBS" ]; do wait -n; done
done
wait
echo; totals
