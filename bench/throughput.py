#!/usr/bin/env python3
"""Jobs per minute of one volseg-server on this machine, 2 workers against 1 (issue 25, item 6).

For each worker count: a real volseg-server on a free loopback port (--listen 127.0.0.1:0),
N jobs submitted one after the other with the reference client (`volseg submit --detach`),
then polled (`volseg jobs list --json`) until every one is final. Throughput is the number of
jobs that succeeded over the server's own clock, from the first job's create_time to the last
job's end_time. The load average before and after each pass is recorded: on a shared machine the
ratio (both passes in one run) is what to read.

  bench/throughput.py                      # 16 jobs at 300k tets, 2 workers then 1
  bench/throughput.py --jobs 4 --target 20000 --input samples/sphere_cap.obj   # a quick check

Input: bench/inputs/armadillo-52k.off (prepared by bench/run.sh) painted with 5 geodesic patches by
`volseg paint`, at radius-edge 2.0 as bench/run.sh runs its 300k rows; else the sample. Writes
bench/results/throughput.json and prints a Markdown table (bench/README.md, "Throughput").
"""
import argparse
import datetime
import json
import os
import signal
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def ts(s):
    # "2026-12-23T21:08:49.397200052Z": keep microseconds for fromisoformat.
    base, frac = s.rstrip("Z").split(".") if "." in s else (s.rstrip("Z"), "0")
    return datetime.datetime.fromisoformat(base + "." + frac[:6].ljust(6, "0")).replace(
        tzinfo=datetime.timezone.utc).timestamp()


def loadavg():
    with open("/proc/loadavg") as f:
        return [float(x) for x in f.read().split()[:3]]


def start_server(server, workers, log):
    p = subprocess.Popen([server, "--listen", "127.0.0.1:0", "--workers", str(workers),
                          "--log-level", "warn", "--queue-size", "64"],
                         stdout=subprocess.PIPE, stderr=log, text=True)
    line = p.stdout.readline()
    prefix = "volseg-server listening on "
    if not line.startswith(prefix):
        p.kill()
        sys.exit("volseg-server did not start: " + line)
    return p, line[len(prefix):].strip()


def run_pass(args, workers, mesh):
    log = open(os.path.join(args.tmp, f"server-{workers}.log"), "w")
    server, addr = start_server(args.server, workers, log)
    try:
        load_before = loadavg()
        ids = []
        for i in range(args.jobs):
            cmd = [args.client, "submit", mesh, "--detach", "-q", "--server", addr,
                   "--target-tets", str(args.target), "--label", f"throughput-{workers}w-{i}"]
            if args.radius_edge_ratio:
                cmd += ["--radius-edge-ratio", str(args.radius_edge_ratio)]
            ids.append(subprocess.run(cmd, check=True, capture_output=True, text=True).stdout.strip())
        final = {"SUCCEEDED", "FAILED", "CANCELLED"}
        while True:
            jobs = json.loads(subprocess.run(
                [args.client, "jobs", "list", "--json", "--all", "--server", addr],
                check=True, capture_output=True, text=True).stdout)
            if all(j["state"] in final for j in jobs if j["id"] in ids) and len(jobs) >= len(ids):
                break
            time.sleep(2)
        rows = []
        for jid in ids:
            j = json.loads(subprocess.run([args.client, "jobs", "get", jid, "--json", "--server", addr],
                                          check=True, capture_output=True, text=True).stdout)
            r = j.get("result", {})
            rows.append({"id": jid, "state": j["state"], "create": ts(j["create_time"]),
                         "start": ts(j["start_time"]), "end": ts(j["end_time"]),
                         "tets": int(r.get("tets", 0)), "verified": r.get("verified", False),
                         "pipeline_s": r.get("pipeline_seconds", 0)})
        load_after = loadavg()
    finally:
        server.send_signal(signal.SIGTERM)
        server.wait(timeout=120)
        log.close()
    t0 = min(r["create"] for r in rows)
    t1 = max(r["end"] for r in rows)
    ok = sum(r["state"] == "SUCCEEDED" for r in rows)
    return {"workers": workers, "jobs": args.jobs, "succeeded": ok,
            "verified": sum(bool(r["verified"]) for r in rows),
            "wall_s": t1 - t0, "jobs_per_minute": 60 * ok / (t1 - t0),
            "mean_job_s": sum(r["end"] - r["start"] for r in rows) / len(rows),
            "mean_tets": sum(r["tets"] for r in rows) / len(rows),
            "load_before": load_before, "load_after": load_after, "rows": rows}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--build", default=os.path.join(ROOT, "build"))
    ap.add_argument("--input", help="a labelled mesh (default: the painted armadillo, else the sample)")
    ap.add_argument("--jobs", type=int, default=16)
    ap.add_argument("--target", type=int, default=300000)
    ap.add_argument("--radius-edge-ratio", type=float, default=None)
    ap.add_argument("--workers", default="2,1", help="worker counts, one pass each, in this order")
    ap.add_argument("--out", default=os.path.join(ROOT, "bench", "results", "throughput.json"))
    args = ap.parse_args()
    args.server = os.path.join(args.build, "server", "volseg-server")
    args.client = os.path.join(args.build, "client", "volseg")
    args.tmp = tempfile.mkdtemp(prefix="volseg-throughput-")
    mesh = args.input
    if mesh is None:
        src = os.path.join(ROOT, "bench", "inputs", "armadillo-52k.off")
        if os.path.exists(src):
            mesh = os.path.join(args.tmp, "armadillo-52k-5.obj")
            subprocess.run([args.client, "paint", src, "-o", mesh, "--labels", "5"], check=True,
                           capture_output=True)
            if args.radius_edge_ratio is None:
                args.radius_edge_ratio = 2.0
        else:
            mesh = os.path.join(ROOT, "samples", "sphere_cap.obj")
    passes = [run_pass(args, int(w), mesh) for w in args.workers.split(",")]
    by = {p["workers"]: p for p in passes}
    ratio = by[2]["jobs_per_minute"] / by[1]["jobs_per_minute"] if 1 in by and 2 in by else None
    out = {"date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
           "input": os.path.relpath(args.input or mesh, ROOT) if args.input else
           ("bench/inputs/armadillo-52k.off painted 5 geodesic" if "armadillo" in mesh else
            "samples/sphere_cap.obj"),
           "target_tets": args.target, "radius_edge_ratio": args.radius_edge_ratio,
           "cores": os.cpu_count(), "passes": passes, "ratio_2_over_1": ratio}
    os.makedirs(os.path.dirname(args.out), exist_ok=True)
    with open(args.out, "w") as f:
        json.dump(out, f, indent=1)
    print(f"{out['input']}, {args.jobs} jobs at {args.target} tets, {out['cores']} cores, {out['date']}")
    print("| workers | succeeded | verified | wall | jobs/min | mean job | mean tets | load before → after |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for p in passes:
        print(f"| {p['workers']} | {p['succeeded']}/{p['jobs']} | {p['verified']} | {p['wall_s']:.0f} s | "
              f"{p['jobs_per_minute']:.2f} | {p['mean_job_s']:.1f} s | {p['mean_tets']:,.0f} | "
              f"{p['load_before'][0]:.1f} → {p['load_after'][0]:.1f} |")
    if ratio:
        print(f"2 workers / 1 worker: {ratio:.2f}x jobs per minute")


if __name__ == "__main__":
    main()
