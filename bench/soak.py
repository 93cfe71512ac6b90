#!/usr/bin/env python3
"""Soak: N small jobs mixed across formats through one volseg-server (issue 23, item 5).

Starts BUILD/server/volseg-server --http-listen 127.0.0.1:0, writes the
fixture FIXTURE (`volseg fixture`, default cube) as OBJ, STL, PLY, OFF, 3MF
and Draco, submits N jobs over REST (round robin over the
formats, CONCURRENCY at a time, target_tets 1500), waits for each to SUCCEED,
fetches its report and one part, and samples the server's RSS (VmRSS) and open
file descriptors (/proc/PID/fd) every SAMPLE jobs. Prints the samples and the
growth after the warm-up (the first WARMUP jobs); exits 1 when RSS grew more
than 20 MB after warm-up or the descriptors grew.

Usage: bench/soak.py [BUILD_DIR] [N] [--fixture F] [--concurrency C] [--warmup W] [--sample S]
Bounded: N jobs, loopback only; the server is stopped (SIGTERM) at the end.
"""
import argparse
import concurrent.futures
import http.client
import json
import os
import signal
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FORMATS = [("obj", "model/obj"), ("stl", "model/stl"), ("ply", "application/x-ply"),
           ("off", "model/x-off"), ("3mf", "model/3mf"), ("drc", "application/x-draco")]


def proc_sample(pid):
    rss = 0
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                rss = int(line.split()[1])
    return rss / 1024.0, len(os.listdir(f"/proc/{pid}/fd"))


def one_job(port, body, ctype):
    c = http.client.HTTPConnection("127.0.0.1", port, timeout=120)
    c.request("POST", "/v1/jobs?discretize.target_tets=1500", body, {"Content-Type": ctype})
    r = c.getresponse()
    job = json.loads(r.read())
    if r.status == 503:  # queue full: retry later
        time.sleep(0.2)
        return one_job(port, body, ctype)
    if r.status != 202:
        raise RuntimeError(f"submit {ctype}: {r.status} {job}")
    path = "/v1/jobs/" + job["id"]
    for _ in range(1200):
        c.request("GET", path)
        j = json.loads(c.getresponse().read())
        if j["state"] in ("SUCCEEDED", "FAILED", "CANCELLED"):
            break
        time.sleep(0.05)
    if j["state"] != "SUCCEEDED":
        raise RuntimeError(f"job {job['id']} ({ctype}) ended {j['state']}: {j.get('error')}")
    for sub in ("/report", "/parts/0?format=stl"):
        c.request("GET", path + sub)
        r = c.getresponse()
        r.read()
        if r.status != 200:
            raise RuntimeError(f"GET {path + sub}: {r.status}")
    c.close()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("build", nargs="?", default=os.path.join(ROOT, "build"))
    ap.add_argument("n", nargs="?", type=int, default=1000)
    ap.add_argument("--fixture", default="cube")
    ap.add_argument("--concurrency", type=int, default=4)
    ap.add_argument("--warmup", type=int, default=100)
    ap.add_argument("--sample", type=int, default=50)
    a = ap.parse_args()
    work = tempfile.mkdtemp(prefix="volseg-soak-")
    bodies = []
    for ext, ctype in FORMATS:
        out = os.path.join(work, a.fixture + "." + ext)
        subprocess.run([os.path.join(a.build, "client", "volseg"), "fixture", a.fixture, "-o", out], check=True)
        bodies.append((open(out, "rb").read(), ctype))
    server = subprocess.Popen([os.path.join(a.build, "server", "volseg-server"), "--listen", "127.0.0.1:0",
                               "--http-listen", "127.0.0.1:0", "--retention-s", "30", "--log-level", "warn"],
                              stdout=subprocess.PIPE, text=True)
    server.stdout.readline()
    port = int(server.stdout.readline().strip().rsplit(":", 1)[1])
    samples = []
    t0 = time.time()
    try:
        done = 0
        with concurrent.futures.ThreadPoolExecutor(a.concurrency) as pool:
            while done < a.n:
                batch = min(a.sample, a.n - done)
                list(pool.map(lambda i: one_job(port, *bodies[(done + i) % len(bodies)]), range(batch)))
                done += batch
                rss, fds = proc_sample(server.pid)
                samples.append((done, rss, fds))
                print(f"{done:5d} jobs  {time.time() - t0:7.1f} s  RSS {rss:7.1f} MB  fds {fds}", flush=True)
    finally:
        server.send_signal(signal.SIGTERM)
        server.wait(60)
    base = next(s for s in samples if s[0] >= a.warmup)
    last = samples[-1]
    growth, fd_growth = last[1] - base[1], last[2] - base[2]
    print(f"after warm-up ({base[0]} jobs): RSS {base[1]:.1f} -> {last[1]:.1f} MB ({growth:+.1f} MB), "
          f"fds {base[2]} -> {last[2]} ({fd_growth:+d}), {a.n} jobs in {time.time() - t0:.0f} s")
    return 0 if growth <= 20 and fd_growth <= 0 else 1


if __name__ == "__main__":
    sys.exit(main())
