#!/usr/bin/env bash
# bench/regress.py with a stand-in volseg_eval (a script that writes its JSON): a row that keeps
# its recorded figures passes, one that loses its verified plan, gains splits, delivers more faces
# below 1° (past 0.1 %) or edges below 1 µm exits 1 and says which, an unknown row and a failing
# run exit 2.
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
report() {  # verified splits tets thickness [short_edges small_angle_faces] (of 10000 faces)
  cat <<JSON
{"volseg": {"tets": $3, "total_s": 1.0, "timings_cpu_s": {"extract": 2.0},
 "stage4": {"verified": $1, "splits": $2},
 "quality": {"thickness_fraction_ok": $4, "extractable_verified": $1, "splits": $2},
 "delivery": {"ok": true, "short_edges": ${5:-0}, "small_angle_faces": ${6:-5}, "faces": 10000}}}
JSON
}
report true 2 310000 0.995 > "$dir/results/runs/row-a.json"
report true 2 310000 0.995 > "$dir/results/runs/row-b.json"
stub() {  # NAME VERIFIED SPLITS [SHORT SMALL]: a volseg_eval that reports these figures
  cat > "$dir/$1" <<STUB
#!/usr/bin/env bash
out=""
while [ \$# -gt 0 ]; do [ "\$1" = --out ] && out=\$2; shift; done
cat > "\$out" <<JSON
$(report "$2" "$3" 305000 0.995 "${4:-0}" "${5:-5}")
JSON
STUB
  chmod +x "$dir/$1"
}
stub same true 2; stub lost false 2; stub more true 5
stub slight true 2 0 9; stub needles true 2 0 30; stub shorts true 2 2 5
printf '#!/usr/bin/env bash\nexit 3\n' > "$dir/broken"; chmod +x "$dir/broken"
args=(--results "$dir/results" --rows row-a,row-b)
"$regress" "${args[@]}" --eval "$dir/same" > "$dir/same.txt" || fail "same figures exit $?: $(cat "$dir/same.txt")"
[ "$(grep -c ' ok$' "$dir/same.txt")" = 2 ] || fail "both rows ok: $(cat "$dir/same.txt")"
rc=0; "$regress" "${args[@]}" --eval "$dir/lost" > "$dir/lost.txt" || rc=$?
[ $rc = 1 ] && grep -q "plan no longer verified" "$dir/lost.txt" || fail "lost plan: exit $rc, $(cat "$dir/lost.txt")"
rc=0; "$regress" "${args[@]}" --eval "$dir/more" > "$dir/more.txt" || rc=$?
[ $rc = 1 ] && grep -q "splits 5 > 2" "$dir/more.txt" || fail "more splits: exit $rc, $(cat "$dir/more.txt")"
"$regress" "${args[@]}" --eval "$dir/slight" > "$dir/slight.txt" || fail "0.09 % below 1° is within the goal: $(cat "$dir/slight.txt")"
grep -q "0.050>0.090" "$dir/slight.txt" || fail "the fraction below 1° is printed: $(cat "$dir/slight.txt")"
rc=0; "$regress" "${args[@]}" --eval "$dir/needles" > "$dir/needles.txt" || rc=$?
[ $rc = 1 ] && grep -q "faces below 1° 0.300 % > 0.050 %" "$dir/needles.txt" || fail "needles: exit $rc, $(cat "$dir/needles.txt")"
rc=0; "$regress" "${args[@]}" --eval "$dir/shorts" > "$dir/shorts.txt" || rc=$?
[ $rc = 1 ] && grep -q "edges below 1 µm 2 > 0" "$dir/shorts.txt" || fail "short edges: exit $rc, $(cat "$dir/shorts.txt")"
rc=0; "$regress" --results "$dir/results" --rows row-c --eval "$dir/same" > /dev/null 2>&1 || rc=$?
[ $rc = 2 ] || fail "unknown row: exit $rc"
rc=0; "$regress" "${args[@]}" --eval "$dir/broken" > /dev/null 2>&1 || rc=$?
[ $rc = 2 ] || fail "a failing run must exit 2, not $rc"
echo "regress.py: ok"
