#!/usr/bin/env bash
# Two builds of volseg_eval on the same inputs, run alternately (A B A B ...),
# so that the machine's drift falls on both alike (bench/README.md, "A/B").
#
#   bench/ab.sh [-n ROUNDS] [-t TARGET_TETS] [-o DIR] EVAL_A EVAL_B MODEL...
#
# MODEL names a prepared input in bench/inputs/ (bench/run.sh makes them; or
# in $VOLSEG_BENCH_INPUTS):
# "knot" is knot-52k.off, "elephant-raw" is elephant-raw.off; labels and
# painter come from bench/models.tsv. Each run is one process with
# --no-baseline. Prints every run's extraction time, TetGen alone, their
# ratio and stage 4's steps, then per build the median ratio; exits 1 if the
# two builds made different plans (order, carved tets, splits, verified) on
# any input, since then the times do not compare like with like.
# Copy each binary before a rebuild: a binary rebuilt mid-run mixes builds.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
INPUTS="${VOLSEG_BENCH_INPUTS:-$ROOT/bench/inputs}"
MODELS="$ROOT/bench/models.tsv"
ROUNDS=2 TARGET=1200000 OUT=""
usage() { echo "usage: bench/ab.sh [-n ROUNDS] [-t TARGET_TETS] [-o DIR] EVAL_A EVAL_B MODEL..." >&2; exit 2; }
while getopts "n:t:o:" opt; do
  case $opt in
    n) ROUNDS=$OPTARG ;;
    t) TARGET=$OPTARG ;;
    o) OUT=$OPTARG ;;
    *) usage ;;
  esac
done
shift $((OPTIND - 1))
[ $# -ge 3 ] || usage
A=$1 B=$2
shift 2
for bin in "$A" "$B"; do [ -x "$bin" ] || { echo "ab.sh: $bin is not an executable" >&2; exit 2; }; done
[[ "$ROUNDS" =~ ^[1-9][0-9]*$ ]] || { echo "ab.sh: -n needs a positive count, not '$ROUNDS'" >&2; exit 2; }
[ -n "$OUT" ] || OUT=$(mktemp -d)
mkdir -p "$OUT"

for model in "$@"; do
  base=${model%-raw}
  input="$INPUTS/$model.off"
  [ "$base" = "$model" ] && input="$INPUTS/$model-52k.off"
  [ -f "$input" ] || { echo "ab.sh: no input $input (run bench/run.sh once to prepare it)" >&2; exit 2; }
  read -r labels painter < <(awk -v m="$base" '$1 == m { print $3, $4 }' "$MODELS")
  [ -n "${labels:-}" ] || { echo "ab.sh: $base is not in $MODELS" >&2; exit 2; }
  for ((r = 1; r <= ROUNDS; r++)); do
    for side in A B; do
      bin=$A
      [ $side = B ] && bin=$B
      json="$OUT/$model.$side.$r.json"
      "$bin" --input "$input" --labels "$labels" --painter "$painter" --target-tets "$TARGET" \
             --radius-edge-ratio 2.0 --name "$model" --out "$json" --no-baseline > "$OUT/$model.$side.$r.log" 2>&1 ||
        { echo "ab.sh: $side run $r on $model failed (see $OUT/$model.$side.$r.log)" >&2; exit 1; }
    done
  done
done

python3 - "$OUT" "$ROUNDS" "$@" <<'PY'
import json, statistics, sys
out, rounds, models = sys.argv[1], int(sys.argv[2]), sys.argv[3:]
same_plans = True
for model in models:
    ratios = {"A": [], "B": []}
    plans = {}
    for r in range(1, rounds + 1):
        for side in "AB":
            d = json.load(open(f"{out}/{model}.{side}.{r}.json"))
            a = d["volseg_report"]["assembly"]
            ext, tg = d["volseg"]["timings_s"]["extract"], d["tetgen_alone"]["seconds"]
            ratios[side].append(ext / tg)
            steps = " ".join(f"{k} {v:.2f}" for k, v in sorted(a["seconds_by_step"].items()))
            print(f"{model} {side} run {r}: extraction {ext:.2f} s, TetGen alone {tg:.2f} s, "
                  f"ratio {ext / tg:.3f} ({steps})")
            plan = (tuple(a["sequence"]), a["carved_tets"], len(a["splits"]), a["verified"])
            plans.setdefault(side, set()).add(plan)
    for side in "AB":
        print(f"{model} {side}: median extraction / TetGen alone {statistics.median(ratios[side]):.3f} "
              f"over {rounds} runs")
    if plans["A"] != plans["B"]:
        same_plans = False
        print(f"{model}: the builds made different plans: A {sorted(plans['A'])} B {sorted(plans['B'])}")
sys.exit(0 if same_plans else 1)
PY
