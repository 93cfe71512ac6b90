#!/usr/bin/env python3
"""PrusaSlicer's own mesh check of a run's delivered part files (issue 21, item 4).

usage: prusa_check.py PARTS_DIR OUT.json

Runs `prusa-slicer --info` on every PARTS_DIR/volseg/*.stl (the part files as
volseg_eval wrote them) and records, per file, what PrusaSlicer reports it
repaired or found: "manifold = no", degenerate facets, open or fixed edges,
facets removed, added or reversed, backwards edges, normals fixed. A file is
clean when none of these appear; a file PrusaSlicer refuses to load is flagged
"not loaded". Writes {"files", "clean", "flagged": {file: [findings]}}; exits 1
when prusa-slicer skips a file.
"""
import glob
import json
import os
import re
import subprocess
import sys

KEYS = ["manifold = no", "degenerate_facets", "open_edges", "edges_fixed", "facets_removed",
        "facets_added", "facets_reversed", "backwards_edges", "normals_fixed"]


def check(stls):
    out = subprocess.run(["prusa-slicer", "--loglevel", "1", "--info"] + stls,
                         capture_output=True, text=True)
    if out.returncode != 0:
        if len(stls) == 1:  # PrusaSlicer refuses to load it at all
            said = [l.strip() for l in (out.stdout + out.stderr).splitlines() if "[trace]" not in l]
            return {os.path.basename(stls[0]): ["not loaded: " + " ".join(l for l in said if l)[-300:]]}
        flagged = {}
        for f in stls:
            flagged.update(check([f]))
        return flagged
    sections, flagged, name = 0, {}, None
    for line in (out.stdout + out.stderr).splitlines():
        m = re.fullmatch(r"\[(.+)\]", line.strip())
        if m:
            name, sections = os.path.basename(m.group(1)), sections + 1
            continue
        for k in KEYS:
            if k in line and name:
                flagged.setdefault(name, []).append(line.strip())
    if sections != len(stls):
        sys.exit("prusa-slicer reported %d of %d files" % (sections, len(stls)))
    return flagged


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    stls = sorted(glob.glob(os.path.join(sys.argv[1], "volseg", "*.stl")))
    if not stls:
        sys.exit("no part files in %s/volseg" % sys.argv[1])
    flagged = {}
    for i in range(0, len(stls), 50):  # a bounded command line
        flagged.update(check(stls[i:i + 50]))
    json.dump({"files": len(stls), "clean": len(stls) - len(flagged), "flagged": flagged},
              open(sys.argv[2], "w"), indent=2)
    print("%d of %d part files clean by PrusaSlicer's check" % (len(stls) - len(flagged), len(stls)))


if __name__ == "__main__":
    main()
