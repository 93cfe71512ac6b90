#!/usr/bin/env bash
# bench/regress.py with a stand-in volseg_eval (a script that writes its JSON): a row that keeps
# its recorded figures passes, one that loses its verified plan or gains splits exits 1 and says
# which, an unknown row and a failing run exit 2.
# Usage: regress_test.sh REGRESS_SCRIPT
set -euo pipefail
regress=$1
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }
mkdir -p "$dir/results/runs"
cat > "$dir/results/plan.txt" <<PLAN
row-a $dir/in.obj 2 none 300000
row-b $dir/in.obj 2 none 300000
PLAN
report() {  # verified splits tets thickness
  cat <<JSON
{"volseg": {"tets": $3, "total_s": 1.0, "timings_cpu_s": {"extract": 2.0},
 "stage4": {"verified": $1, "splits": $2},
 "quality": {"thickness_fraction_ok": $4, "extractable_verified": $1, "splits": $2},
 "delivery": {"ok": true, "short_edges": 0, "small_angle_faces": 0, "faces": 10}}}
JSON
}
report true 2 310000 0.995 > "$dir/results/runs/row-a.json"
report true 2 310000 0.995 > "$dir/results/runs/row-b.json"
stub() {  # NAME VERIFIED SPLITS: a volseg_eval that reports these figures
  cat > "$dir/$1" <<STUB
#!/usr/bin/env bash
out=""
while [ \$# -gt 0 ]; do [ "\$1" = --out ] && out=\$2; shift; done
cat > "\$out" <<JSON
$(report "$2" "$3" 305000 0.995)
JSON
STUB
  chmod +x "$dir/$1"
}
stub same true 2; stub lost false 2; stub more true 5
printf '#!/usr/bin/env bash\nexit 3\n' > "$dir/broken"; chmod +x "$dir/broken"
args=(--results "$dir/results" --rows row-a,row-b)
"$regress" "${args[@]}" --eval "$dir/same" > "$dir/same.txt" || fail "same figures exit $?: $(cat "$dir/same.txt")"
[ "$(grep -c ' ok$' "$dir/same.txt")" = 2 ] || fail "both rows ok: $(cat "$dir/same.txt")"
rc=0; "$regress" "${args[@]}" --eval "$dir/lost" > "$dir/lost.txt" || rc=$?
[ $rc = 1 ] && grep -q "plan no longer verified" "$dir/lost.txt" || fail "lost plan: exit $rc, $(cat "$dir/lost.txt")"
rc=0; "$regress" "${args[@]}" --eval "$dir/more" > "$dir/more.txt" || rc=$?
[ $rc = 1 ] && grep -q "splits 5 > 2" "$dir/more.txt" || fail "more splits: exit $rc, $(cat "$dir/more.txt")"
rc=0; "$regress" --results "$dir/results" --rows row-c --eval "$dir/same" > /dev/null 2>&1 || rc=$?
[ $rc = 2 ] || fail "unknown row: exit $rc"
rc=0; "$regress" "${args[@]}" --eval "$dir/broken" > /dev/null 2>&1 || rc=$?
[ $rc = 2 ] || fail "a failing run must exit 2, not $rc"
echo "regress.py: ok"
