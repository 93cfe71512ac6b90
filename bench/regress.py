#!/usr/bin/env python3
"""Re-run chosen benchmark rows and compare them with the recorded runs (bench/results/runs).

Stage 4 reacts strongly to upstream changes: a merge can cost a CAD row its verified plan or add
splits without any test failing. Run this before and after a merge:

    bench/regress.py                       # the four KiCad rows and the sphere-cap fixture
    bench/regress.py --rows cad-lqfp48-300k,knot-300k --eval build/bench/volseg_eval
    bench/regress.py --flags "--trim on"   # an option's effect on the recorded plans

Each row runs with the flags of bench/results/plan.txt (the same as bench/run.sh, without the
baseline) into a scratch directory; nothing under bench/results is written. Exit status 1 when a
row regresses against its recorded run:
  - the plan was verified and is not;
  - more splits than recorded;
  - wall thickness below 99 % of samples and lower than recorded by more than 0.2 points;
  - the delivered files fail their read-back check;
  - delivered tets outside the asked size ±25 % when the recorded run was inside;
  - delivered part faces with an angle below 1° (delivery.small_angle_faces / delivery.faces) above
    0.1 % and above the recorded fraction by a clear margin (× 1.25 plus 0.02 points);
  - more delivered part edges below 1 µm (delivery.short_edges) than recorded (any, where it had none).
Exit status 2 on a usage error or a run that fails.
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile

BENCH = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(BENCH)
DEFAULT_ROWS = ["cad-crystal-300k", "cad-dip20socket-300k", "cad-lqfp48-300k",
                "cad-dipswitch-300k", "fixture-sphere-cap-300k"]
RADIUS_EDGE = "2.0"  # bench/run.sh's RADIUS_EDGE
SMALL_ANGLE_GOAL = 0.001   # issue 21 item 4: at most 0.1 % of part faces below 1°
SMALL_ANGLE_MARGIN = 1.25  # a regression is above the recorded fraction × this ...
SMALL_ANGLE_SLACK = 0.0002  # ... plus this (0.02 points)


def plan_rows(plan_path):
    rows = {}
    with open(plan_path) as f:
        for line in f:
            parts = line.split()
            if len(parts) >= 5:
                rows[parts[0]] = dict(input=parts[1], labels=parts[2], painter=parts[3],
                                      target=int(parts[4]))
    return rows


def figures(run):
    v = run["volseg"]
    q = v["quality"]
    d = v.get("delivery", {})
    return dict(verified=bool(v.get("stage4", {}).get("verified", q.get("extractable_verified"))),
                splits=int(v.get("stage4", {}).get("splits", q.get("splits", 0))),
                tets=int(v["tets"]),
                thickness=float(q.get("thickness_fraction_ok", 1.0)),
                delivered=bool(d.get("ok", True)),
                short_edges=int(d.get("short_edges", 0)),
                small_angle=int(d.get("small_angle_faces", 0)),
                faces=int(d.get("faces", 0)),
                extract_cpu=float(v["timings_cpu_s"].get("extract", 0.0)),
                total_s=float(v.get("total_s", 0.0)))


def regressions(old, new, target):
    out = []
    if old["verified"] and not new["verified"]:
        out.append("plan no longer verified")
    if new["splits"] > old["splits"]:
        out.append("splits %d > %d" % (new["splits"], old["splits"]))
    if new["thickness"] < 0.99 and new["thickness"] < old["thickness"] - 0.002:
        out.append("thickness %.2f %% < %.2f %%" % (100 * new["thickness"], 100 * old["thickness"]))
    if old["delivered"] and not new["delivered"]:
        out.append("delivered files fail their check")
    inside = lambda n: 0.75 * target <= n <= 1.25 * target
    if inside(old["tets"]) and not inside(new["tets"]):
        out.append("tets %d outside the asked %d ±25 %%" % (new["tets"], target))
    small_old, small_new = small_angle_fraction(old), small_angle_fraction(new)
    if small_new > SMALL_ANGLE_GOAL and small_new > SMALL_ANGLE_MARGIN * small_old + SMALL_ANGLE_SLACK:
        out.append("faces below 1° %.3f %% > %.3f %%" % (100 * small_new, 100 * small_old))
    if new["short_edges"] > old["short_edges"]:
        out.append("edges below 1 µm %d > %d" % (new["short_edges"], old["short_edges"]))
    return out


def small_angle_fraction(fig):
    return fig["small_angle"] / fig["faces"] if fig["faces"] else 0.0


def run_row(evaluate, name, row, scratch, flags):
    out = os.path.join(scratch, name + ".json")
    cmd = [evaluate, "--name", name, "--input", row["input"], "--labels", row["labels"],
           "--painter", row["painter"], "--target-tets", str(row["target"]),
           "--radius-edge-ratio", RADIUS_EDGE, "--no-baseline",
           "--parts-dir", os.path.join(scratch, name), "--out", out] + flags
    done = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    if done.returncode != 0 or not os.path.exists(out):
        sys.stderr.write("%s: volseg_eval failed (exit %d):\n%s\n"
                         % (name, done.returncode, done.stdout[-2000:]))
        return None
    with open(out) as f:
        return json.load(f)


def usage_error(message):
    sys.stderr.write("regress: %s\n" % message)
    return 2


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rows", default=",".join(DEFAULT_ROWS),
                    help="comma-separated row names of bench/results/plan.txt")
    ap.add_argument("--eval", default=os.path.join(ROOT, "build-release", "bench", "volseg_eval"),
                    help="the volseg_eval binary to run")
    ap.add_argument("--results", default=os.path.join(BENCH, "results"),
                    help="where plan.txt and runs/ are")
    ap.add_argument("--keep", help="keep the new runs' JSON and parts in this directory")
    ap.add_argument("--flags", default="",
                    help="more volseg_eval switches for every row, e.g. \"--trim on\"")
    args = ap.parse_args()
    if not os.access(args.eval, os.X_OK):
        return usage_error("%s is not an executable volseg_eval" % args.eval)
    plan = plan_rows(os.path.join(args.results, "plan.txt"))
    names = [n for n in args.rows.split(",") if n]
    unknown = [n for n in names if n not in plan]
    if unknown:
        return usage_error("not rows of %s: %s" % (os.path.join(args.results, "plan.txt"),
                                                   ", ".join(unknown)))
    scratch = args.keep or tempfile.mkdtemp(prefix="volseg-regress-")
    os.makedirs(scratch, exist_ok=True)
    failed, broken = 0, 0
    print("%-24s %-9s %-7s %-17s %-15s %-11s %-13s %-9s %s" % (
        "row", "verified", "splits", "tets", "thickness", "extract s", "<1° %", "<1 µm", "verdict"))
    for name in names:
        recorded = os.path.join(args.results, "runs", name + ".json")
        if not os.path.exists(recorded):
            print("%-24s no recorded run" % name)
            broken += 1
            continue
        with open(recorded) as f:
            old = figures(json.load(f))
        run = run_row(args.eval, name, plan[name], scratch, args.flags.split())
        if run is None:
            broken += 1
            continue
        new = figures(run)
        bad = regressions(old, new, plan[name]["target"])
        failed += bool(bad)
        print("%-24s %-9s %-7s %-17s %-15s %-11s %-13s %-9s %s" % (
            name, "%s>%s" % ("y" if old["verified"] else "n", "y" if new["verified"] else "n"),
            "%d>%d" % (old["splits"], new["splits"]), "%d>%d" % (old["tets"], new["tets"]),
            "%.2f>%.2f" % (100 * old["thickness"], 100 * new["thickness"]),
            "%.1f>%.1f" % (old["extract_cpu"], new["extract_cpu"]),
            "%.3f>%.3f" % (100 * small_angle_fraction(old), 100 * small_angle_fraction(new)),
            "%d>%d" % (old["short_edges"], new["short_edges"]),
            "; ".join(bad) if bad else "ok"))
        sys.stdout.flush()
    if broken:
        return 2
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
