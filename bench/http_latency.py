#!/usr/bin/env python3
"""Kept-alive GET latency of the REST face (issue 23: Nagle met delayed ACKs).

Submits samples/sphere_cap.obj once, then times N GET /v1/jobs/{id} on one
kept-alive connection and N on fresh connections, and prints p50/p90 in ms.
Usage: bench/http_latency.py HOST:PORT [N]   (a running volseg-server --http-listen)
"""
import http.client
import json
import os
import statistics
import sys
import time


def timed(conn_factory, path, n):
    out = []
    conn = conn_factory()
    for _ in range(n):
        t = time.perf_counter()
        conn.request("GET", path)
        r = conn.getresponse()
        r.read()
        out.append((time.perf_counter() - t) * 1000)
        if r.getheader("Connection", "").lower() == "close" or r.will_close:
            conn.close()
            conn = conn_factory()
    return out


def main():
    host, port = sys.argv[1].rsplit(":", 1)
    n = int(sys.argv[2]) if len(sys.argv) > 2 else 500
    mesh = open(os.path.join(os.path.dirname(__file__), "..", "samples", "sphere_cap.obj"), "rb").read()
    c = http.client.HTTPConnection(host, int(port))
    c.request("POST", "/v1/jobs?input_format=obj&discretize.target_tets=3000", mesh,
              {"Content-Type": "model/obj"})
    job = json.loads(c.getresponse().read())
    path = "/v1/jobs/" + job["id"]
    kept = timed(lambda: http.client.HTTPConnection(host, int(port)), path, n)

    def fresh_each():
        class Fresh:
            def request(self, m, p):
                self.c = http.client.HTTPConnection(host, int(port))
                self.c.request(m, p, headers={"Connection": "close"})

            def getresponse(self):
                return self.c.getresponse()

            def close(self):
                self.c.close()
        return Fresh()
    fresh = timed(fresh_each, path, n)
    for name, xs in (("kept-alive", kept), ("fresh connection", fresh)):
        xs = sorted(xs)
        print(f"{name:17s} GET {path}: p50 {statistics.median(xs):.2f} ms, "
              f"p90 {xs[int(0.9 * len(xs))]:.2f} ms, n {len(xs)}")


if __name__ == "__main__":
    main()
