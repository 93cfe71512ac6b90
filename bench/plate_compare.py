#!/usr/bin/env python3
"""Print time and filament of the oriented plate against the parts as placed (docs/plate.md).

    bench/plate_compare.py OUT.json MODEL [MODEL ...] [--volseg build/client/volseg]

For each model: `volseg segment --plate` twice, once with the orientation rules
(--plate-orient best) and once keeping the model's orientation (--plate-orient
keep: parts only dropped onto the bed and arranged the same way). Every plate
file of both is sliced by PrusaSlicer with bench/print_profile.ini (automatic
supports on) and --dont-arrange; the G-code's "estimated printing time (normal
mode)", "filament used [mm]" and "[cm3]", and the support extrusion (the
length of the moves under ";TYPE:Support material" and "Support material
interface") are summed over the plates.
"""
import argparse
import json
import os
import re
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
TIME_RE = re.compile(r"; estimated printing time \(normal mode\) = (.*)")
UNITS = {"d": 86400, "h": 3600, "m": 60, "s": 1}


def duration(text):
    return sum(int(v) * UNITS[u] for v, u in re.findall(r"(\d+)([dhms])", text))


def gcode_figures(path):
    out = {"time_s": None, "filament_mm": None, "filament_cm3": None, "support_e_mm": 0.0}
    kind, e_prev = "", 0.0
    for line in open(path, errors="replace"):
        if line.startswith(";TYPE:"):
            kind = line[6:].strip()
        elif line.startswith("G92 E0"):
            e_prev = 0.0
        elif line.startswith("G1") and " E" in line:
            m = re.search(r" E([-\d.]+)", line)
            if m:
                e = float(m.group(1))
                if "Support" in kind and e > e_prev:
                    out["support_e_mm"] += e - e_prev
                e_prev = e
        m = TIME_RE.match(line)
        if m:
            out["time_s"] = duration(m.group(1))
        if line.startswith("; filament used [mm] ="):
            out["filament_mm"] = float(line.split("=")[1])
        if line.startswith("; filament used [cm3] ="):
            out["filament_cm3"] = float(line.split("=")[1])
    return out


def run_case(volseg, model, orient, tmp, extra):
    outdir = os.path.join(tmp, os.path.basename(model) + "-" + orient)
    # Exit 1 with the files written (a delivered part file with a defect, the
    # collar's known zero-area face) still leaves a plate to slice.
    proc = subprocess.run([volseg, "segment", "-q", model, "-o", outdir, "--plate", "--plate-orient", orient] + extra)
    if proc.returncode not in (0, 1) or not os.path.exists(os.path.join(outdir, "report.json")):
        raise RuntimeError("volseg segment failed on %s (exit %d)" % (model, proc.returncode))
    report = json.load(open(os.path.join(outdir, "report.json")))
    total = {"plates": report["plate"]["plates"], "time_s": 0, "filament_mm": 0.0, "filament_cm3": 0.0,
             "support_e_mm": 0.0, "overhang_area_mm2": 0.0}
    for p in report["parts"]:
        total["overhang_area_mm2"] += p["plate"]["overhang_area_mm2"]
    for f in report["plate"]["files"]:
        gcode = os.path.join(outdir, f + ".gcode")
        subprocess.run(["prusa-slicer", "--load", os.path.join(HERE, "print_profile.ini"), "--export-gcode",
                        "--dont-arrange", "-o", gcode, os.path.join(outdir, f)],
                       check=True, capture_output=True)
        g = gcode_figures(gcode)
        for k in ("time_s", "filament_mm", "filament_cm3", "support_e_mm"):
            total[k] += g[k]
    total["criteria"] = [p["plate"]["criterion"] for p in report["parts"]]
    total["segment_exit"] = proc.returncode
    return total


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out")
    ap.add_argument("models", nargs="+")
    ap.add_argument("--volseg", default=os.path.join(HERE, "..", "build", "client", "volseg"))
    ap.add_argument("--target-tets", default="50000")
    args = ap.parse_args()
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        for model in args.models:
            extra = ["--target-tets", args.target_tets]
            row = {"model": model}
            for orient in ("keep", "best"):
                row[orient] = run_case(args.volseg, model, orient, tmp, extra)
            results.append(row)
            k, b = row["keep"], row["best"]
            print("%s: time %d -> %d s, filament %.0f -> %.0f mm, support %.0f -> %.0f mm, overhang %.0f -> %.0f mm2"
                  % (model, k["time_s"], b["time_s"], k["filament_mm"], b["filament_mm"], k["support_e_mm"],
                     b["support_e_mm"], k["overhang_area_mm2"], b["overhang_area_mm2"]), flush=True)
    json.dump(results, open(args.out, "w"), indent=1)


if __name__ == "__main__":
    sys.exit(main())
