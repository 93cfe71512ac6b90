#!/usr/bin/env bash
# bench/prepare_inputs must hand volseg inputs that its validation accepts. A
# tetrahedron with one face split at a point 1e-13 mm off an edge: the third
# face on that edge is a cap of (near) zero area, as the self-intersection
# repair left one on the 50k-vertex dragon. volseg refuses the raw file;
# prepare_inputs must flip the cap away and the result must validate.
# Usage: prepare_inputs_test.sh PREPARE_INPUTS VOLSEG_CLI
set -euo pipefail
prep=$1 cli=$2
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
cat > "$dir/cap.off" <<'MESH'
OFF
5 6 0
0 0 0
2 0 0
0 2 0
0 0 2
1 1e-13 0
3 2 1 4
3 2 4 0
3 0 4 1
3 0 1 3
3 0 3 2
3 1 2 3
MESH
fail() { echo "FAIL: $*" >&2; exit 1; }
"$cli" inspect "$dir/cap.off" > "$dir/raw.txt" || true
grep -q "DEGENERATE_FACE" "$dir/raw.txt" || fail "the fixture is not refused as degenerate: $(cat "$dir/raw.txt")"
"$prep" "$dir/cap.off" "$dir/out.off" --no-remesh > "$dir/out.json" || fail "prepare_inputs failed"
grep -q '"degenerate_faces_fixed": 1,' "$dir/out.json" || fail "no degenerate face fixed: $(cat "$dir/out.json")"
grep -q '"faces": 6,' "$dir/out.json" || fail "a flip keeps the face count: $(cat "$dir/out.json")"
"$cli" inspect --allow-single-label "$dir/out.off" > "$dir/fixed.txt" || fail "volseg inspect refused the result: $(cat "$dir/fixed.txt")"
grep -q "valid: yes" "$dir/fixed.txt" || fail "the result does not validate: $(cat "$dir/fixed.txt")"
echo "ok"
