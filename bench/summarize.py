#!/usr/bin/env python3
"""Writes bench/results/summary.md and the PNG plots from the run JSONs.

    bench/summarize.py [RESULTS_DIR] [--plan bench/results/plan.txt]

Reads RESULTS_DIR/runs/*.json (volseg_eval), *.print.json (slice.py) and
inputs.json (prepare_inputs), and the run plan (one run name per line, as
bench/run.sh wrote it) to say which planned runs did not finish. Plots need
gnuplot. Goals are the issue's; a missed goal is said so, not hidden.
"""
import argparse
import datetime
import glob
import json
import math
import os
import subprocess

GIB = 1024.0



def pieces_cell(r):
    """'thin of pieces', and how many of the pieces had no wall sample."""
    cell = "%d of %d" % (len(r["thin_pieces"]), r["pieces"])
    if r.get("unsampled_pieces"):
        cell += " (%d not sampled)" % len(r["unsampled_pieces"])
    return cell

def load(path):
    with open(path) as f:
        return json.load(f)


def fmt(x, digits=3):
    if x is None:
        return "n/a"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, int):
        return "{:,}".format(x)
    if x != 0 and (abs(x) < 1e-3 or abs(x) >= 1e6):
        return "%.2e" % x
    return ("%." + str(digits) + "g") % x


def hms(seconds):
    if seconds is None:
        return "n/a"
    h, rem = divmod(int(round(seconds)), 3600)
    return "%dh%02dm" % (h, rem // 60)


def loglog_fit(xs, ys):
    """Least squares of log y = a log x + b; returns (a, b, r2)."""
    pts = [(math.log(x), math.log(y)) for x, y in zip(xs, ys) if x > 0 and y > 0]
    n = len(pts)
    if n < 2:
        return None
    mx = sum(p[0] for p in pts) / n
    my = sum(p[1] for p in pts) / n
    sxx = sum((p[0] - mx) ** 2 for p in pts)
    if sxx == 0:
        return None
    a = sum((p[0] - mx) * (p[1] - my) for p in pts) / sxx
    b = my - a * mx
    ss_tot = sum((p[1] - my) ** 2 for p in pts)
    ss_res = sum((p[1] - (a * p[0] + b)) ** 2 for p in pts)
    return a, b, (1 - ss_res / ss_tot) if ss_tot > 0 else 1.0


def gnuplot(script, cwd):
    try:
        subprocess.run(["gnuplot"], input=script, text=True, cwd=cwd, check=True,
                       capture_output=True)
        return True
    except (OSError, subprocess.CalledProcessError) as e:
        print("summarize: gnuplot failed: %s" % getattr(e, "stderr", e))
        return False


STAGES = ["validate", "tetrahedralize", "tetrahedralize_discarded", "label", "partition", "parts", "smooth", "thickness",
          "extract", "verify"]


def extract_ratio(r):
    """Stage 4's time over TetGen alone in the same run (issue 5's benchmark figure)."""
    t = r["volseg"]["timings_s"].get("extract")
    tg = r["tetgen_alone"]["seconds"]
    return None if t is None or not tg > 0 else t / tg


REST = ["label", "partition", "parts", "smooth", "thickness", "extract", "verify"]


def rest_ratio(r):
    """Issue 25: the pipeline but TetGen and validation (wall) over TetGen alone."""
    t = r["volseg"]["timings_s"]
    return sum(t.get(s) or 0 for s in REST) / r["tetgen_alone"]["seconds"]


def rest_profile(w, big):
    """Per-stage CPU (user + system) of the rest of the pipeline at >= 1M tets,
    against TetGen's CPU in the same run (runs with report.json timings_cpu_s)."""
    prof = [r for r in big if r["volseg"].get("timings_cpu_s") and r["tetgen_alone"].get("cpu_seconds")]
    w("## The rest of the pipeline against TetGen (issue 25)\n")
    w("Goal: every stage but TetGen (label, partition, parts, smooth, thickness, extract, verify) "
      "<= 0.3x TetGen alone at >= 1M tets, in the same run. Wall seconds (all runs at >= 1M tets):\n")
    w("| run | tets | TetGen alone s | rest s | rest / TetGen | " + " | ".join(s + " s" for s in REST) + " |")
    w("| --- " * (5 + len(REST)) + "|")
    for r in big:
        t = r["volseg"]["timings_s"]
        w("| %s | %s | %.1f | %.1f | %.2f | %s |" % (
            r["name"], fmt(r["volseg"]["tets"]), r["tetgen_alone"]["seconds"],
            sum(t.get(s) or 0 for s in REST), rest_ratio(r), " | ".join("%.2f" % (t.get(s) or 0) for s in REST)))
    if not prof:
        w("")
        return
    w("\nCPU seconds (user + system, every thread; report.json `timings_cpu_s`), and each over "
      "TetGen's CPU: TetGen alone, and (own) the TetGen child inside volseg's stage 1. CPU time "
      "is less inflated than wall time by the other jobs on the machine:\n")
    w("| run | TetGen alone CPU s | own TetGen CPU s | rest CPU s | rest / TetGen | rest / own TetGen | "
      + " | ".join(s + " CPU s (/ TetGen)" for s in REST) + " |")
    w("| --- " * (6 + len(REST)) + "|")
    for r in prof:
        c = r["volseg"]["timings_cpu_s"]
        tg, own = r["tetgen_alone"]["cpu_seconds"], c.get("tetrahedralize") or 0
        rest = sum(c.get(s) or 0 for s in REST)
        w("| %s | %.2f | %.2f | %.2f | %.2f | %s | %s |" % (
            r["name"], tg, own, rest, rest / tg, "%.2f" % (rest / own) if own > 0 else "n/a",
            " | ".join("%.2f (%.2f)" % (c.get(s) or 0, (c.get(s) or 0) / tg) for s in REST)))
    w("")


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    ap = argparse.ArgumentParser()
    ap.add_argument("results", nargs="?", default=os.path.join(here, "results"))
    ap.add_argument("--plan", default=None)
    args = ap.parse_args()
    res = args.results
    runs_dir = os.path.join(res, "runs")
    plan_path = args.plan or os.path.join(res, "plan.txt")

    runs = {}
    for p in sorted(glob.glob(os.path.join(runs_dir, "*.json"))):
        if p.endswith(".print.json") or p.endswith(".prusa.json"):
            continue
        r = load(p)
        rep = r.pop("volseg_report", None) or {}  # keep only what the notes need
        worst = None
        for f in rep.get("interfaces", []):
            if worst is None or f["mean_abs_curvature"] > worst["mean_abs_curvature"]:
                worst = f
        r["worst_interface"] = worst
        r["tetgen_choice"] = rep.get("tetgen_choice")
        # Parts thinner than the minimum wall (or below 1 mm^3) that are not a
        # whole painted patch: the pieces of stage 4's bi-splits.
        splits = (rep.get("assembly") or {}).get("splits") or []
        pieces = {q for sp in splits if isinstance(sp, dict) for q in sp.get("pieces", [])}
        # A piece with no wall sample (its outer triangles all have their
        # corners on its loops, so no contour crosses them) has no measured
        # thickness: its min_mm of 0 is not a wall, so only its volume judges it.
        thin, unsampled = [], []
        for part in rep.get("parts", []):
            if part.get("region") not in pieces:
                continue
            wt = (part.get("wall_thickness") or {}).get("after_smoothing") or {}
            sampled = (wt.get("samples") or 0) > 0 and wt.get("min_mm") is not None
            if not sampled:
                unsampled.append(part["index"])
            if (sampled and wt["min_mm"] < 1.0) or part.get("volume_mm3", 1) < 1.0:
                thin.append(part["index"])
        r["thin_pieces"] = thin
        r["unsampled_pieces"] = unsampled
        r["pieces"] = len(pieces)
        r["regions"] = (rep.get("input") or {}).get("regions")
        r["tetgen_switches_used"] = rep.get("tetgen_switches")
        runs[r["name"]] = r
        pp = p[:-5] + ".print.json"
        if os.path.exists(pp):
            r["print"] = load(pp)
        pc = p[:-5] + ".prusa.json"
        if os.path.exists(pc):
            r["prusa"] = load(pc)
    inputs = load(os.path.join(res, "inputs.json")) if os.path.exists(
        os.path.join(res, "inputs.json")) else {}
    plan = []
    if os.path.exists(plan_path):
        plan = [l.split()[0] for l in open(plan_path) if l.strip() and not l.startswith("#")]
    missing = [n for n in plan if n not in runs]

    main_runs = [r for n, r in runs.items() if not n.startswith("scaling-")]
    scaling_runs = [r for n, r in runs.items() if n.startswith("scaling-")]

    def key(r):
        return (r["name"].rsplit("-", 1)[0], r["volseg"]["tets"])
    main_runs.sort(key=key)

    out = []
    w = out.append
    w("# volseg benchmark: real models at the paper's scale\n")
    w("Generated %s by `bench/summarize.py` from `bench/results/runs/*.json` "
      "(one JSON per run; field meanings in bench/README.md).\n" %
      datetime.datetime.utcnow().strftime("%Y-%m-%d %H:%M UTC"))
    loads = [r["machine"].get("load_average_start", 0) for r in runs.values()]
    if runs:
        any_run = next(iter(runs.values()))
        w("Machine: %d hardware threads, shared with other jobs: the 1-minute load average "
          "at the start of the runs ranged %.1f-%.1f, so absolute times are inflated; the ratios "
          "to TetGen alone, measured in the same process, are what to read.\n" %
          (any_run["machine"]["hardware_threads"], min(loads), max(loads)))
    w("## Completion\n")
    w("%d runs finished%s: %s." % (len(runs), (" of %d planned" % len(plan)) if plan else "",
                                   ", ".join(n for n in (plan or sorted(runs)) if n in runs)))
    sliced = [n for n, r in runs.items() if r.get("print")]
    w("\nPrint time estimated for: %s." % (", ".join(sorted(sliced)) if sliced else "none"))
    if missing:
        w("\n**Not finished (no JSON):** %s." % ", ".join(missing))
        w("")
        for n in missing:
            lp = os.path.join(res, "logs", n + ".log")
            last = [l.strip() for l in open(lp)] if os.path.exists(lp) else []
            last = [l for l in last if l]
            w("- %s: %s" % (n, ("`%s`" % last[-1][:300]) if last else "not started (the run was "
                              "stopped before it)"))
    else:
        w("\nEvery planned run finished.")
    w("")
    stage4 = any(r["volseg"]["stage4"]["available"] for r in runs.values())
    if not stage4:
        w("\nExtraction refinement (stage 4) is not in this build: splits and "
          "\"extractable verified\" read **n/a (stage 4 not in this build)**.")
    w("\n")

    # ---- goals ----
    w("## Goals\n")
    w("| goal | measured | met? |")
    w("| --- | --- | --- |")

    def goal(text, measured, ok):
        w("| %s | %s | %s |" % (text, measured, "n/a" if ok is None else ("yes" if ok else "**NO**")))

    checked = [r for r in main_runs + scaling_runs if r.get("prusa")]
    if checked:
        clean = [r for r in checked if r["prusa"]["clean"] == r["prusa"]["files"]]
        goal("PrusaSlicer's check clean on every part of every run (issue 21; runs checked so far)",
             "%d of %d checked runs clean (%d of %d part files); %d runs not checked yet" % (
                 len(clean), len(checked), sum(r["prusa"]["clean"] for r in checked),
                 sum(r["prusa"]["files"] for r in checked), len(runs) - len(checked)),
             len(clean) == len(checked))

    big = [r for r in main_runs + scaling_runs if r["volseg"]["tets"] >= 1_000_000]
    if big:
        worst = max(big, key=lambda r: r["volseg"]["total_s"])
        within = sum(1 for r in big if r["volseg"]["total_s"] <= 60)
        goal("runs with >= 1M tets end to end <= 60 s",
             "%d of %d; slowest: %s, %s tets, %.0f s" % (within, len(big), worst["name"],
                                                        fmt(worst["volseg"]["tets"]),
                                                        worst["volseg"]["total_s"]),
             all(r["volseg"]["total_s"] <= 60 for r in big))
    else:
        goal("runs with >= 1M tets end to end <= 60 s", "no run reached 1M tets", None)
    big_ext = [r for r in big if extract_ratio(r) is not None]
    if big_ext:
        worst = max(big_ext, key=extract_ratio)
        within = sum(1 for r in big_ext if extract_ratio(r) <= 0.25)
        goal("extraction / TetGen alone <= 0.25 at >= 1M tets (issue 5)",
             "%d of %d; worst: %s %.2f" % (within, len(big_ext), worst["name"], extract_ratio(worst)),
             within == len(big_ext))
    if big:
        worst = max(big, key=rest_ratio)
        within = sum(1 for r in big if rest_ratio(r) <= 0.3)
        goal("the rest of the pipeline (all but TetGen and validation) / TetGen alone <= 0.3 at >= 1M "
             "tets (issue 25)", "%d of %d; worst: %s %.2f" % (within, len(big), worst["name"], rest_ratio(worst)),
             within == len(big))
    allr = main_runs + scaling_runs
    if allr:
        worst = max(allr, key=lambda r: r["volseg"]["total_over_tetgen"])
        within = sum(1 for r in allr if r["volseg"]["total_over_tetgen"] <= 2)
        goal("total / TetGen alone <= 2 (every run)",
             "%d of %d; worst: %s %.2f" % (within, len(allr), worst["name"],
                                          worst["volseg"]["total_over_tetgen"]),
             all(r["volseg"]["total_over_tetgen"] <= 2 for r in allr))
    if big:
        worst = max(big, key=lambda r: r["volseg"]["peak_rss_mb"])
        goal("peak RSS <= 4 GiB at >= 1M tets", "worst: %s %.2f GiB" % (
            worst["name"], worst["volseg"]["peak_rss_mb"] / GIB),
            all(r["volseg"]["peak_rss_mb"] <= 4 * GIB for r in big))
    qs = [(r["name"], r["volseg"]["quality"]) for r in main_runs]
    if qs:
        bad = [n for n, q in qs if q["attribute_conformance"] != 1.0]
        goal("attribute conformance 100%", "min %.6f%s" % (
            min(q["attribute_conformance"] for _, q in qs),
            (" (below: %s)" % ", ".join(bad)) if bad else ""), not bad)
        bad = [n for n, q in qs if not q["relative_volume_error"] < 1e-6]
        goal("volume error < 1e-6", "max %s%s" % (
            fmt(max(q["relative_volume_error"] for _, q in qs)),
            (" (over: %s)" % ", ".join(bad)) if bad else ""), not bad)
        bad = [n for n, q in qs if q["watertight_parts"] != q["parts"]]
        goal("every part watertight", "%d of %d runs%s" % (
            len(qs) - len(bad), len(qs), (" (not: %s)" % ", ".join(bad)) if bad else ""), not bad)
        ext = [q.get("extractable_verified") for _, q in qs]
        if all(e is None for e in ext):
            goal("every plan verified extractable", "n/a (stage 4 not in this build)", None)
        else:
            bad = [n for n, q in qs if q.get("extractable_verified") is not True]
            goal("every plan verified extractable", "%d of %d" % (len(qs) - len(bad), len(qs)), not bad)
        bad = [n for n, q in qs if q["thickness_fraction_ok"] < 0.99]
        goal(">= 99% of wall-thickness samples meet the minimum", "min %.1f%%%s" % (
            100 * min(q["thickness_fraction_ok"] for _, q in qs),
            (" (below: %s)" % ", ".join(bad)) if bad else ""), not bad)
        att = [(n, q) for n, q in qs if "thickness_fraction_ok_attainable" in q]
        if att:
            bad = [n for n, q in att if q["thickness_fraction_ok_attainable"] < 0.99]
            goal(">= 99% of the attainable wall-thickness samples meet the minimum (samples where "
                 "the input itself is thinner left out)", "min %.1f%%%s; %d of %d runs measured" % (
                     100 * min(q["thickness_fraction_ok_attainable"] for _, q in att),
                     (" (below: %s)" % ", ".join(bad)) if bad else "", len(att), len(qs)), not bad)
        bad = [n for n, q in qs if q.get("interface_fold_fraction", 0) > 0.03]
        goal("interface edges folding by more than 30 deg (area-weighted) <= 3% (issue 21)",
             "%d of %d; worst %.1f%%" % (len(qs) - len(bad), len(qs),
                                       100 * max(q.get("interface_fold_fraction", 0) for _, q in qs)),
             not bad)
        delivered = [r for r in main_runs + scaling_runs if r["volseg"].get("delivery", {}).get("faces")]
        if delivered:
            share = lambda r: r["volseg"]["delivery"]["small_angle_faces"] / r["volseg"]["delivery"]["faces"]
            bad = [r["name"] for r in delivered if share(r) > 0.001]
            goal("part faces with an angle below 1 deg <= 0.1% (issue 21)", "%d of %d%s" % (
                len(delivered) - len(bad), len(delivered), (" (over: %s)" % ", ".join(bad)) if bad else ""),
                not bad)
            made = lambda r: (r["volseg"]["delivery"]["small_angle_faces"] -
                              r["volseg"]["delivery"]["input_small_angle_faces"]) / r["volseg"]["delivery"]["faces"]
            own = [r for r in delivered if "input_small_angle_faces" in r["volseg"]["delivery"]]
            bad = [r["name"] for r in own if made(r) > 0.001]
            goal("part faces with an angle below 1 deg that the pipeline made <= 0.1% (input triangles "
                 "kept whole, the model's own needles, left out)", "%d of %d%s; %d of %d runs measured" % (
                     len(own) - len(bad), len(own), (" (over: %s)" % ", ".join(bad)) if bad else "",
                     len(own), len(delivered)), bool(own) and not bad)
            bad = [r["name"] for r in delivered if r["volseg"]["delivery"]["short_edges"] > 0]
            goal("no part edge shorter than 1 um (issue 21)", "%d of %d%s" % (
                len(delivered) - len(bad), len(delivered), (" (not: %s)" % ", ".join(bad)) if bad else ""),
                not bad)
        with_base = [r for r in main_runs if r.get("baseline")]
        bad_a = [r["name"] for r in with_base if not r["volseg"]["quality"]["interface_area_mm2"] <
                 r["baseline"]["quality"]["interface_area_mm2"]]
        goal("interface area below the baseline's (every run)",
             "%d of %d%s" % (len(with_base) - len(bad_a), len(with_base),
                             (" (not: %s)" % ", ".join(bad_a)) if bad_a else ""), not bad_a)
        bad_h = [r["name"] for r in with_base if not r["volseg"]["quality"]["interface_mean_abs_curvature"]
                 < r["baseline"]["quality"]["interface_mean_abs_curvature"]]
        goal("interface mean abs curvature below the baseline's (every run)",
             "%d of %d%s" % (len(with_base) - len(bad_h), len(with_base),
                             (" (not: %s)" % ", ".join(bad_h)) if bad_h else ""), not bad_h)
        at_scale = "interface_mean_abs_curvature_at_scale"
        scaled = [r for r in with_base if at_scale in r["volseg"]["quality"] and at_scale in r["baseline"]["quality"]]
        if scaled:
            bad_s = [r["name"] for r in scaled
                     if not r["volseg"]["quality"][at_scale] < r["baseline"]["quality"][at_scale]]
            radii = sorted({r["volseg"]["quality"]["min_thickness_mm"] for r in scaled})
            goal("interface mean abs curvature at the printer's scale (balls of %s mm, the minimum "
                 "thickness) below the baseline's (every run)" % "/".join("%g" % x for x in radii),
                 "%d of %d%s" % (len(scaled) - len(bad_s), len(scaled),
                                 (" (not: %s)" % ", ".join(bad_s)) if bad_s else ""), not bad_s)
    w("")

    # ---- inputs ----
    if inputs:
        w("## Inputs\n")
        model_runs = [r for r in main_runs if not r["name"].startswith("fixture-")]
        sizes = [r["input"]["vertices"] for r in model_runs]
        if sizes:
            ok = all(50_000 <= v <= 200_000 for v in sizes)
            w("**Input size (50k-200k vertices, the paper's): %s** — the model runs' inputs have "
              "%s-%s vertices. Both resolutions of a model are tetrahedralized from the same "
              "remeshed input (`<model>-<N>k`) with TetGen's radius-edge bound %s (bench/README.md, "
              "\"Resolutions\"). `-raw`: the source, closed and scaled only (the scaling runs). "
              "Every model is scaled to a 100 mm longest side.\n" % (
                  "met" if ok else "missed", fmt(min(sizes)), fmt(max(sizes)),
                  ", ".join(sorted({"%.1f" % r.get("radius_edge_ratio", 1.6) for r in model_runs}))))
        w("| model | source | holes filled | remeshed | vertices | faces | genus | painter | labels |")
        w("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
        for name, i in sorted(inputs.items()):
            w("| %s | %s | %s | %s | %s | %s | %s | %s | %s |" % (
                name, os.path.basename(i.get("source", "")), fmt(i.get("holes_filled")),
                fmt(i.get("remeshed")), fmt(i.get("vertices")), fmt(i.get("faces")),
                fmt(i.get("genus")), i.get("painter", ""), fmt(i.get("labels"))))
        w("")

    # ---- performance ----
    w("## Time and memory (volseg)\n")
    w("| run | input V | tets | parts | splits | TetGen alone s | volseg total s | total / TetGen | total / own TetGen | "
      "extract / TetGen | peak RSS MiB | load | " + " | ".join(s + " s" for s in STAGES) + " |")
    w("| --- " * (12 + len(STAGES)) + "|")
    for r in main_runs + sorted(scaling_runs, key=key):
        v = r["volseg"]
        t = v["timings_s"]
        splits = v["quality"].get("splits")
        own = t.get("tetrahedralize") or 0
        w("| %s | %s | %s | %s | %s | %.1f | %.1f | %.2f | %s | %s | %.0f | %.1f | %s |" % (
            r["name"], fmt(r["input"]["vertices"]), fmt(v["tets"]), fmt(v["parts"]),
            "n/a" if splits is None else fmt(splits), r["tetgen_alone"]["seconds"], v["total_s"],
            v["total_over_tetgen"], "%.2f" % (v["total_s"] / own) if own > 0 else "n/a",
            "%.2f" % extract_ratio(r) if extract_ratio(r) is not None else "n/a",
            v["peak_rss_mb"], r["machine"].get("load_average_start", 0),
            " | ".join("%.2f" % (t.get(s) or 0) for s in STAGES)))
    w("\n\"total / TetGen\" is the goal's ratio: volseg's total over TetGen alone, run right after "
      "in the same process. The machine's load changes between the two, so TetGen's own time "
      "differs between them by up to 1.6x here; \"total / own TetGen\" divides by the TetGen run "
      "inside volseg's stage 1 instead, which shared the load of the rest of the run.")
    w("\n\"load\": the machine's 1-minute load average when the run started (2 cores). "
      "\"tetrahedralize\" is TetGen inside volseg's stage 1 (the attempt kept), "
      "\"tetrahedralize_discarded\" the TetGen attempts thrown away, \"label\" the rest of stage 1 "
      "(labels, multi-label split; in runs before 2026-12-24, whose report has no "
      "\"tetrahedralize_discarded\", also the attempts thrown away).")
    notes = [(r["name"], x) for r in main_runs + scaling_runs for x in r["volseg"].get("warnings", [])
             if "did not finish" in x or "flat" in x]
    if notes:
        w("\nStage-1 warnings (TetGen):\n")
        for n, x in notes:
            w("- %s: %s" % (n, x))
    w("\nTetGen switches: `%s` (max volume per input), same in volseg's stage 1 and in TetGen alone.\n"
      % (main_runs[0]["tetgen_alone"]["switches"].split("a")[0] + "a<max volume>JnzQ"
         if main_runs else "n/a"))

    if big:
        rest_profile(w, sorted(big, key=lambda r: r["name"]))

    # ---- size asked and switches (issue 25) ----
    sized = [r for r in main_runs + sorted(scaling_runs, key=key) if r.get("tetgen_choice")]
    if sized:
        w("## Size asked for and TetGen's switches (issue 25)\n")
        inside = [r for r in sized if abs(r["volseg"]["tets"] / r["target_tets"] - 1) <= 0.25]
        wasted = [r for r in sized
                  if r["tetgen_choice"].get("discarded_s", 0) > 0.10 * r["volseg"]["total_s"]]
        w("Delivered tets (stage 4's splits included) within 25%% of `--target-tets`: **%d of %d** "
          "runs (a run whose surface alone forces more counts as in range when it used the fewest "
          "possible: %s). Time in thrown-away TetGen attempts above 10%% of the run: **%d of %d** "
          "runs.\n" % (
              len(inside) + sum(1 for r in sized if r not in inside
                                and r["tetgen_choice"].get("surface_bound_tets")),
              len(sized),
              ", ".join(r["name"] for r in sized if r["tetgen_choice"].get("surface_bound_tets"))
              or "none", len(wasted), len(sized)))
        w("| run | target | TetGen tets | delivered | delivered / target | boundary | switches | "
          "thrown away s | thrown away / total | race's other run s |")
        w("| --- " * 10 + "|")
        for r in sized:
            c = r["tetgen_choice"]
            v = r["volseg"]
            w("| %s | %s | %s | %s | %.2f | %s | `%s` | %.2f | %.1f%% | %.2f |" % (
                r["name"], fmt(r["target_tets"]), fmt(v["tetgen_tets"]), fmt(v["tets"]),
                v["tets"] / r["target_tets"], c.get("boundary", "n/a"),
                r.get("tetgen_switches_used") or "", c.get("discarded_s", 0),
                100 * c.get("discarded_s", 0) / v["total_s"], c.get("race_loser_s", 0)))
        w("\nWhy each choice (report.json `tetgen_choice.reason`):\n")
        for r in sized:
            w("- %s: %s" % (r["name"], r["tetgen_choice"].get("reason", "")))
        w("")

    # ---- CAD inputs (issue 25, item 3) ----
    cad = [r for r in main_runs if r["name"].startswith("cad-")]
    if cad:
        w("## CAD inputs: KiCad models (kicad-packages3d, bench/kicad_to_obj.py)\n")
        w("Goals: every plan verified; <= 60 s end to end; no part thinner than the 1 mm "
          "minimum wall (or below 1 mm^3) unless it is a whole painted patch. A split piece "
          "with no wall sample (no contour crosses its outer triangles) is judged by its "
          "volume only and counted as not sampled.\n")
        w("| run | faces | labels | patches | parts | splits | plan verified | total s | "
          "total / TetGen alone | split pieces below the minimum | tets (target) |")
        w("| --- " * 11 + "|")
        for r in cad:
            v = r["volseg"]
            w("| %s | %s | %s | %s | %s | %s | %s | %.1f | %.2f | %s | %s (%s) |" % (
                r["name"], fmt(r["input"]["faces"]), r["input"]["labels"], r["regions"],
                v["parts"], v["quality"].get("splits"), v["quality"].get("extractable_verified"),
                v["total_s"], v["total_over_tetgen"],
                pieces_cell(r), fmt(v["tets"]),
                fmt(r["target_tets"])))
        w("")

    # ---- quality ----
    w("## Quality: volseg | baseline (nearest painted face, no smoothing)\n")
    w("| run | parts | conformance | volume error | watertight parts | valid parts | "
      "thickness >= min | interface area mm2 | interface mean abs H 1/mm | "
      "interface mean abs H at 1 mm 1/mm | extractable verified |")
    w("| --- " * 11 + "|")

    def pair(r, f, cell=fmt):
        v = r["volseg"]["quality"].get(f)
        b = r["baseline"]["quality"].get(f) if r.get("baseline") else None
        return "%s \\| %s" % (cell(v), cell(b))
    for r in main_runs:
        vq = r["volseg"]["quality"]
        bq = r["baseline"]["quality"] if r.get("baseline") else None
        ext = vq.get("extractable_verified")
        w("| %s | %s | %s | %s | %s | %s | %s | %s | %s | %s | %s |" % (
            r["name"], pair(r, "parts"),
            pair(r, "attribute_conformance", lambda x: "n/a" if x is None else "%.6f" % x),
            pair(r, "relative_volume_error"),
            "%d/%d \\| %s" % (vq["watertight_parts"], vq["parts"],
                              "%d/%d" % (bq["watertight_parts"], bq["parts"]) if bq else "n/a"),
            "%d/%d \\| %s" % (vq["valid_parts"], vq["parts"],
                              "%d/%d" % (bq["valid_parts"], bq["parts"]) if bq else "n/a"),
            pair(r, "thickness_fraction_ok", lambda x: "n/a" if x is None else "%.1f%%" % (100 * x)),
            pair(r, "interface_area_mm2", lambda x: "n/a" if x is None else "%.0f" % x),
            pair(r, "interface_mean_abs_curvature", lambda x: "n/a" if x is None else "%.3f" % x),
            pair(r, "interface_mean_abs_curvature_at_scale", lambda x: "n/a" if x is None else "%.3f" % x),
            ("n/a (stage 4 not in this build)" if ext is None and not r["volseg"]["stage4"]["available"]
             else fmt(ext)) + " \\| not attempted"))
    high = [r for r in main_runs if r.get("baseline") and r["worst_interface"] and
            r["volseg"]["quality"]["interface_mean_abs_curvature"] >=
            r["baseline"]["quality"]["interface_mean_abs_curvature"]]
    for r in high:
        f = r["worst_interface"]
        b = f.get("before_smoothing") or {}
        w("\n%s: volseg's mean |H| is above the baseline's; its worst interface, parts %s "
          "(%d triangles, %.0f mm2), has mean |H| %.2f 1/mm after smoothing (%s before)." % (
              r["name"], f["parts"], f["triangles"], f["area_mm2"], f["mean_abs_curvature"],
              "%.2f" % b["mean_abs_curvature"] if "mean_abs_curvature" in b else "n/a"))
    w("\nThe baseline has no assembly plan (nothing to verify). \"valid parts\" is verify.h's "
      "PartCheck::ok(): watertight, connected, single-label, free of self-intersections.\n")

    # ---- print time ----
    if checked:
        w("## PrusaSlicer's check of the part files (issue 21, bench/prusa_check.py)\n")
        w("`prusa-slicer --info` on every volseg part STL as written; a file is clean when PrusaSlicer "
          "reports it manifold and repaired nothing (no degenerate facets, open or fixed edges, "
          "facets removed, added or reversed). Runs without a check ran before the check was added.\n")
        w("\"volseg check\" is `volseg segment`'s own delivered-file check (delivery.h) of the same files, "
          "which makes the CLI exit 1 and the service fail the job; \"faces < 1°\" and \"edges < 1 µm\" "
          "are its figures over all parts (issue 21: at most 0.1 %, none); \"of them the input's\" are input "
          "triangles kept whole (the outer surface must stay the input's, so their needles are the model's own).\n")
        w("| run | part files | PrusaSlicer clean | flagged (first findings) | volseg check | faces < 1° | "
          "of them the input's | edges < 1 µm |")
        w("| --- | --- | --- | --- | --- | --- | --- | --- |")
        for r in sorted(checked, key=lambda r: r["name"]):
            f = r["prusa"]["flagged"]
            first = "; ".join("%s: %s" % (k, v[0][:80]) for k, v in list(f.items())[:2])
            d = r["volseg"].get("delivery")
            own = ("ok" if d["ok"] else "**%d failed**" % d["failed_parts"]) if d else "n/a"
            small = "%.3f %%" % (100.0 * d["small_angle_faces"] / d["faces"]) if d and d["faces"] else "n/a"
            inherited = fmt(d["input_small_angle_faces"]) if d and "input_small_angle_faces" in d else "n/a"
            w("| %s | %d | %d | %s | %s | %s | %s | %s |" % (r["name"], r["prusa"]["files"], r["prusa"]["clean"],
                                                         first or "-", own, small, inherited,
                                                         fmt(d["short_edges"]) if d else "n/a"))
        w("")

    printed = [r for r in main_runs if r.get("print")]
    if printed:
        w("## Print time (PrusaSlicer estimate, bench/print_profile.ini)\n")
        w("| run | volseg parts sliced | volseg print time | baseline parts sliced | "
          "baseline print time | volseg / baseline | baseline, longest piece per label only |")
        w("| --- | --- | --- | --- | --- | --- | --- |")
        for r in printed:
            p = r["print"]
            v, b = p.get("volseg"), p.get("baseline")

            def cell(m):
                return "n/a" if not m else "%d (%d failed)" % (m["parts_sliced"], m["parts_failed"])
            ratio = (v["print_time_s"] / b["print_time_s"]) if v and b and b["print_time_s"] else None
            main = None
            if b:
                longest = {}
                for part in b["per_part"]:
                    label = part["part"].rsplit("-label-", 1)[-1].split(".")[0]
                    longest[label] = max(longest.get(label, 0), part["print_s"])
                main = sum(longest.values())
            w("| %s | %s | %s | %s | %s | %s | %s |" % (r["name"], cell(v), hms(v and v["print_time_s"]),
                                                       cell(b), hms(b and b["print_time_s"]),
                                                       "n/a" if ratio is None else "%.2f" % ratio,
                                                       hms(main)))
        w("\nEach part sliced on its own, as placed, with automatic supports; a part PrusaSlicer "
          "cannot slice (\"There is an object with no extrusions in the first layer\": fragments a "
          "few tets thick) is counted as failed and adds no time. The baseline's part sets are the "
          "face-connected pieces of each label, so its sum includes every small fragment's own "
          "print; the last column keeps only the longest print per label, which separates the "
          "fragments' cost from that of the main pieces.\n")

    # ---- scaling ----
    plots = os.path.join(res, "plots")
    os.makedirs(plots, exist_ok=True)
    models = sorted({r["name"].split("-")[1] for r in scaling_runs})
    fits = {}
    if scaling_runs:
        w("## Scaling (volseg, 2 models, raw surfaces)\n")
        w("Fitted exponents: least squares of log y = a log(tets) + b.\n")
        w("| model | points | tets range | time exponent (R2) | TetGen-alone exponent (R2) | "
          "memory exponent (R2) |")
        w("| --- | --- | --- | --- | --- | --- |")
        for m in models:
            rs = sorted([r for r in scaling_runs if r["name"].split("-")[1] == m],
                        key=lambda r: r["volseg"]["tets"])
            xs = [r["volseg"]["tets"] for r in rs]
            ft = loglog_fit(xs, [r["volseg"]["total_s"] for r in rs])
            fg = loglog_fit(xs, [r["tetgen_alone"]["seconds"] for r in rs])
            fm = loglog_fit(xs, [r["volseg"]["peak_rss_mb"] for r in rs])
            fits[m] = (ft, fm)
            with open(os.path.join(plots, "scaling-%s.dat" % m), "w") as f:
                f.write("# tets total_s tetgen_s peak_rss_mb\n")
                for r in rs:
                    f.write("%d %g %g %g\n" % (r["volseg"]["tets"], r["volseg"]["total_s"],
                                              r["tetgen_alone"]["seconds"], r["volseg"]["peak_rss_mb"]))

            def c(fit):
                return "n/a" if not fit else "%.2f (%.3f)" % (fit[0], fit[2])
            w("| %s | %d | %s-%s | %s | %s | %s |" % (m, len(rs), fmt(xs[0]), fmt(xs[-1]), c(ft), c(fg),
                                                     c(fm)))
        w("\n![scaling time](plots/scaling_time.png) ![scaling memory](plots/scaling_memory.png)\n")

    # ---- plots ----
    made = []
    if main_runs:
        with open(os.path.join(plots, "stages.dat"), "w") as f:
            f.write("run tetgen_alone " + " ".join(STAGES) + "\n")
            for r in main_runs:
                t = r["volseg"]["timings_s"]
                f.write("%s %g %s\n" % (r["name"], r["tetgen_alone"]["seconds"],
                                        " ".join("%g" % (t.get(s) or 0) for s in STAGES)))
        cols = len(STAGES) + 2
        ok = gnuplot("""set terminal pngcairo size 1400,600 font ',10'
set output 'stages.png'
set title 'volseg wall time per stage (stacked) next to TetGen alone on the same input (black dot)'
set style data histograms
set style histogram rowstacked
set style fill solid 0.85 border -1
set boxwidth 0.75
set key outside right top
set ylabel 'seconds'
set xtics rotate by -40 scale 0
set key autotitle columnheader
plot 'stages.dat' using 3:xtic(1), for [i=4:%d] '' using i, \
     '' using 0:2 with points lc rgb 'black' pt 7 ps 2 title 'TetGen alone'
""" % cols, plots)
        if ok:
            made.append("stages.png")
        with open(os.path.join(plots, "quality.dat"), "w") as f:
            f.write("run volseg_area baseline_area volseg_H baseline_H volseg_thick baseline_thick\n")
            for r in main_runs:
                if not r.get("baseline"):
                    continue
                vq, bq = r["volseg"]["quality"], r["baseline"]["quality"]
                f.write("%s %g %g %g %g %g %g\n" % (
                    r["name"], vq["interface_area_mm2"], bq["interface_area_mm2"],
                    vq["interface_mean_abs_curvature"], bq["interface_mean_abs_curvature"],
                    100 * vq["thickness_fraction_ok"], 100 * bq["thickness_fraction_ok"]))
        ok = gnuplot("""set terminal pngcairo size 1400,1200 font ',10'
set output 'quality.png'
set multiplot layout 3,1
set style data histograms
set style histogram clustered gap 1
set style fill solid 0.85 border -1
set xtics rotate by -40 scale 0
set key top left
set key autotitle columnheader
set yrange [0:*]
set title 'interface area (mm^2): volseg vs baseline'
plot 'quality.dat' using 2:xtic(1) title 'volseg', '' using 3 title 'baseline'
set title 'interface mean |H| (1/mm)'
plot 'quality.dat' using 4:xtic(1) title 'volseg', '' using 5 title 'baseline'
set title 'wall-thickness samples meeting the 1 mm minimum (%; axis from 90)'
set yrange [90:100.5]
plot 'quality.dat' using 6:xtic(1) title 'volseg', '' using 7 title 'baseline'
unset multiplot
""", plots)
        if ok:
            made.append("quality.png")
    if printed:
        with open(os.path.join(plots, "print.dat"), "w") as f:
            f.write("run volseg_h baseline_h\n")
            for r in printed:
                v, b = r["print"].get("volseg"), r["print"].get("baseline")
                f.write("%s %g %g\n" % (r["name"], (v["print_time_s"] if v else 0) / 3600,
                                        (b["print_time_s"] if b else 0) / 3600))
        if gnuplot("""set terminal pngcairo size 1200,500 font ',10'
set output 'print_time.png'
set title 'FDM print time estimate, sum over parts (h)'
set key top left
set style data histograms
set style histogram clustered gap 1
set style fill solid 0.85 border -1
set xtics rotate by -40 scale 0
set key autotitle columnheader
set yrange [0:*]
plot 'print.dat' using 2:xtic(1) title 'volseg', '' using 3 title 'baseline'
""", plots):
            made.append("print_time.png")
    if models:
        def plot_scaling(col, ylabel, out_name, which):
            lines, fit_defs = [], []
            for i, m in enumerate(models):
                fit = fits[m][which]
                lines.append("'scaling-%s.dat' using 1:%d with points pt 7 ps 1.5 lc %d title '%s'" %
                             (m, col, i + 1, m))
                if fit:
                    lines.append("exp(%g)*x**%g with lines lc %d title '%s fit: exponent %.2f'" %
                                 (fit[1], fit[0], i + 1, m, fit[0]))
            return gnuplot("""set terminal pngcairo size 900,600 font ',10'
set output '%s'
set logscale xy
set xlabel 'tets'
set ylabel '%s'
set key top left
set grid
plot %s
""" % (out_name, ylabel, ", ".join(lines)), plots)
        if plot_scaling(2, "volseg total seconds", "scaling_time.png", 0):
            made.append("scaling_time.png")
        if plot_scaling(4, "peak RSS MiB", "scaling_memory.png", 1):
            made.append("scaling_memory.png")
    if made:
        w("## Plots\n")
        for m in made:
            if not m.startswith("scaling"):
                w("![%s](plots/%s)\n" % (m[:-4], m))

    with open(os.path.join(res, "summary.md"), "w") as f:
        f.write("\n".join(out) + "\n")
    print("summarize: %d runs, %d missing, wrote %s" % (len(runs), len(missing),
                                                       os.path.join(res, "summary.md")))


if __name__ == "__main__":
    main()
