#!/usr/bin/env bash
# bench/prusa_check.py must count a part file clean only when PrusaSlicer's own
# check repairs nothing, and flag one it repairs or cannot load. A closed
# tetrahedron (clean), the same plus a zero-area facet (PrusaSlicer removes
# it) and a file PrusaSlicer refuses to load.
# Usage: prusa_check_test.sh PRUSA_CHECK_PY
set -euo pipefail
check=$1
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
mkdir -p "$dir/volseg"
facet() { printf 'facet normal 0 0 0\nouter loop\nvertex %s\nvertex %s\nvertex %s\nendloop\nendfacet\n' "$1" "$2" "$3"; }
tet() {
  facet "0 0 0" "0 10 0" "10 0 0"; facet "0 0 0" "10 0 0" "0 0 10"
  facet "0 0 0" "0 0 10" "0 10 0"; facet "10 0 0" "0 10 0" "0 0 10"
}
{ echo "solid t"; tet; echo "endsolid t"; } > "$dir/volseg/a_clean.stl"
{ echo "solid t"; tet; facet "0 0 0" "10 0 0" "5 0 0"; echo "endsolid t"; } > "$dir/volseg/b_degenerate.stl"
printf 'solid t\nendsolid t\n' > "$dir/volseg/c_empty.stl"
python3 "$check" "$dir" "$dir/out.json"
python3 - "$dir/out.json" <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))
assert r["files"] == 3 and r["clean"] == 1, r
assert set(r["flagged"]) == {"b_degenerate.stl", "c_empty.stl"}, r
assert any("facets_removed" in x or "degenerate" in x for x in r["flagged"]["b_degenerate.stl"]), r
assert r["flagged"]["c_empty.stl"][0].startswith("not loaded"), r
print("prusa_check: clean and flagged files told apart:", r["flagged"])
PY
