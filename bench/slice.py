#!/usr/bin/env python3
"""FDM print-time estimate of every part of one run, per method (bench/README.md).

    bench/slice.py PARTS_DIR OUT.json [--profile bench/print_profile.ini]

PARTS_DIR holds volseg/ and baseline/ with one STL per part (volseg_eval
--parts-dir). Each part is sliced on its own with PrusaSlicer's CLI and the
profile, centred on the bed; the estimate is the G-code's
"; estimated printing time (normal mode)" comment. A part PrusaSlicer cannot
slice (e.g. a fragment thinner than a layer) is listed under "failed" and
adds nothing to the sum.
"""
import argparse
import concurrent.futures
import json
import os
import re
import subprocess
import sys
import tempfile
import time

TIME_RE = re.compile(r"; estimated printing time \(normal mode\) = (.*)")
UNITS = {"d": 86400, "h": 3600, "m": 60, "s": 1}


def parse_duration(text):
    total = 0
    for value, unit in re.findall(r"(\d+)([dhms])", text):
        total += int(value) * UNITS[unit]
    return total


def slice_part(stl, profile, timeout):
    with tempfile.TemporaryDirectory() as tmp:
        gcode = os.path.join(tmp, "part.gcode")
        cmd = ["prusa-slicer", "--load", profile, "--export-gcode", "--center", "125,105",
               "--ensure-on-bed", "-o", gcode, stl]
        try:
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
        except subprocess.TimeoutExpired:
            return None, "timeout after %d s" % timeout
        if proc.returncode != 0 or not os.path.exists(gcode):
            lines = (proc.stderr or proc.stdout or "").strip().splitlines()
            return None, " ".join(lines[-2:]) if lines else "exit %d" % proc.returncode
        with open(gcode, errors="replace") as f:
            for line in f:
                m = TIME_RE.match(line)
                if m:
                    return parse_duration(m.group(1)), None
        return None, "no time estimate in the G-code"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("parts_dir")
    ap.add_argument("out")
    ap.add_argument("--profile", default=os.path.join(os.path.dirname(__file__), "print_profile.ini"))
    ap.add_argument("--timeout", type=int, default=600, help="seconds per part")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="slicers at a time")
    args = ap.parse_args()

    result = {"profile": os.path.basename(args.profile), "slicer": "prusa-slicer"}
    try:
        ver = subprocess.run(["prusa-slicer", "--help"], capture_output=True, text=True).stdout
        result["slicer"] = ver.splitlines()[0].strip() if ver else "prusa-slicer"
    except OSError as e:
        sys.exit("slice.py: prusa-slicer not found (%s); bench/run.sh installs it" % e)
    for method in ("volseg", "baseline"):
        d = os.path.join(args.parts_dir, method)
        if not os.path.isdir(d):
            result[method] = None
            continue
        parts, failed, total = [], [], 0
        t0 = time.time()
        names = sorted(n for n in os.listdir(d) if n.endswith(".stl"))
        # Parts are independent: slice them args.jobs at a time (results in name order).
        with concurrent.futures.ThreadPoolExecutor(max_workers=args.jobs) as pool:
            estimates = list(pool.map(
                lambda n: slice_part(os.path.join(d, n), args.profile, args.timeout), names))
        for name, (seconds, error) in zip(names, estimates):
            if seconds is None:
                failed.append({"part": name, "error": error})
            else:
                parts.append({"part": name, "print_s": seconds})
                total += seconds
        result[method] = {"parts_sliced": len(parts), "parts_failed": len(failed),
                          "print_time_s": total, "slicing_wall_s": round(time.time() - t0, 1),
                          "per_part": parts, "failed": failed}
    tmp = args.out + ".tmp"
    with open(tmp, "w") as f:
        json.dump(result, f, indent=2)
        f.write("\n")
    os.replace(tmp, args.out)
    for method in ("volseg", "baseline"):
        r = result[method]
        if r:
            print("%s %s: %d parts, %.2f h (%d failed)" % (os.path.basename(args.out), method,
                  r["parts_sliced"], r["print_time_s"] / 3600, r["parts_failed"]))


if __name__ == "__main__":
    main()
