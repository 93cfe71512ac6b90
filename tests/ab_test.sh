#!/usr/bin/env bash
# bench/ab.sh with stand-in builds (scripts that write volseg_eval's JSON):
# the medians it prints are those of the runs, both builds run every round,
# a difference in the plans fails it, and a missing input is refused.
# Usage: ab_test.sh AB_SCRIPT
set -euo pipefail
ab=$1
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }
mkdir -p "$dir/inputs"
: > "$dir/inputs/knot-52k.off"
# stub EXTRACT CARVED: writes a report; counts its runs in its own file
stub() {
  cat > "$dir/$1" <<STUB
#!/usr/bin/env bash
out=""
while [ \$# -gt 0 ]; do [ "\$1" = --out ] && out=\$2; shift; done
n=\$(cat "$dir/$1.count" 2>/dev/null || echo 0); echo \$((n + 1)) > "$dir/$1.count"
ext=\$(awk -v a=$2 -v n=\$n 'BEGIN { print a + n }')
cat > "\$out" <<JSON
{"volseg": {"timings_s": {"extract": \$ext}}, "tetgen_alone": {"seconds": 10},
 "volseg_report": {"assembly": {"sequence": [1, 0], "carved_tets": $3, "splits": [], "verified": true,
                                "seconds_by_step": {"carve": 0.5}}}}
JSON
STUB
  chmod +x "$dir/$1"
}
stub a 1 7 ; stub b 2 7 ; stub c 1 8
export VOLSEG_BENCH_INPUTS="$dir/inputs"
"$ab" -n 3 -o "$dir/out1" "$dir/a" "$dir/b" knot > "$dir/same.txt" || fail "same plans exit $?: $(cat "$dir/same.txt")"
# A's extraction is 1, 2, 3 s over 3 runs (median 2 / 10), B's 2, 3, 4 (median 3 / 10).
grep -q "knot A: median extraction / TetGen alone 0.200 over 3 runs" "$dir/same.txt" || fail "A median: $(cat "$dir/same.txt")"
grep -q "knot B: median extraction / TetGen alone 0.300 over 3 runs" "$dir/same.txt" || fail "B median: $(cat "$dir/same.txt")"
[ "$(cat "$dir/a.count")" = 3 ] && [ "$(cat "$dir/b.count")" = 3 ] || fail "each build runs every round"
[ "$(grep -c "knot [AB] run" "$dir/same.txt")" = 6 ] || fail "every run is printed"
rc=0
"$ab" -n 1 -o "$dir/out2" "$dir/a" "$dir/c" knot > "$dir/diff.txt" || rc=$?
[ $rc = 1 ] || fail "different plans must exit 1, not $rc"
grep -q "different plans" "$dir/diff.txt" || fail "no word of the plans: $(cat "$dir/diff.txt")"
rc=0
"$ab" "$dir/a" "$dir/b" lion > "$dir/missing.txt" 2>&1 || rc=$?
[ $rc = 2 ] && grep -q "no input" "$dir/missing.txt" || fail "a missing input: exit $rc, $(cat "$dir/missing.txt")"
rc=0
"$ab" -n 0 "$dir/a" "$dir/b" knot > /dev/null 2>&1 || rc=$?
[ $rc = 2 ] || fail "-n 0 must be refused"
echo "ab.sh: ok"
