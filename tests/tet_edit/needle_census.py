#!/usr/bin/env python3
"""Where the part triangles with an angle below 1 deg are (issue 21, item 4).

usage: needle_census.py INPUT.obj PARTS_DIR/volseg

Reads the input (OBJ with usemtl labels, as bench/kicad_to_obj.py writes it)
and the part STL files volseg_eval --parts-dir wrote, and sorts every part
triangle with an angle below 1 deg (each part's triangles: an interface face
counts once per part, as delivery.h counts) into
  outer kept      its corners are an input triangle's corners
  outer piece     inside one input triangle, not all of its corners (a cut split it)
  outer flipped   in an input triangle's plane, over two coplanar ones (outer_flips.h)
  interface       anything else
(float32 files: "in" means within 2e-5 mm of the plane and of the triangle).
An outer one is "inherent" when its smallest corner is a corner of the
input's exactly coplanar same-label patch (exact rational arithmetic) whose
own angle there is below 1 deg: no triangulation of that patch, whatever
points it adds or flips it makes, is without an angle below 1 deg there.
With --input-only, the same for the input's own triangles alone.
"""
import glob
import math
import struct
import sys
from fractions import Fraction


def load_obj(path):
    V, T, M, names, mat = [], [], [], {}, 0
    for line in open(path):
        s = line.split()
        if not s:
            continue
        if s[0] == "v":
            V.append(tuple(float(x) for x in s[1:4]))
        elif s[0] == "usemtl":
            mat = names.setdefault(s[1], len(names))
        elif s[0] == "f":
            T.append([int(x.split("/")[0]) - 1 for x in s[1:4]])
            M.append(mat)
    return V, T, M


def sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def angles(P):
    out = []
    for i in range(3):
        u, w = sub(P[(i + 1) % 3], P[i]), sub(P[(i + 2) % 3], P[i])
        c = cross(u, w)
        out.append(math.degrees(math.atan2(math.sqrt(dot(c, c)), dot(u, w))))
    return out


def coplanar(V, a, b, c, d):  # exact: doubles are rationals
    A, B, C, D = ([Fraction(x) for x in V[i]] for i in (a, b, c, d))
    u, v, w = sub(B, A), sub(C, A), sub(D, A)
    return dot(u, cross(v, w)) == 0


def patch_ids(V, T, M):
    """Connected exactly coplanar same-label patches of the input."""
    edges = {}
    for i, t in enumerate(T):
        for k in range(3):
            a, b = t[k], t[(k + 1) % 3]
            edges.setdefault((min(a, b), max(a, b)), []).append(i)
    parent = list(range(len(T)))

    def find(x):
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    for (a, b), fs in edges.items():
        if len(fs) == 2 and M[fs[0]] == M[fs[1]]:
            d = [x for x in T[fs[1]] if x not in (a, b)][0]
            if coplanar(V, *T[fs[0]], d):
                parent[find(fs[0])] = find(fs[1])
    return [find(i) for i in range(len(T))]


def sharp_corners(V, T, M, pid):
    """(patch, position rounded to 1e-4 mm) of the patch corners below 1 deg."""
    wedge = {}
    for i, t in enumerate(T):
        an = angles([V[x] for x in t])
        for k in range(3):
            wedge[(pid[i], t[k])] = wedge.get((pid[i], t[k]), 0) + an[k]
    out = {}
    for (p, v), w in wedge.items():
        if w < 1:
            out.setdefault(p, []).append(V[v])
    return out


def is_sharp(sharp, patch, p):
    return any(math.dist(p, c) < 1e-4 for c in sharp.get(patch, []))


def read_stl(path):
    data = open(path, "rb").read()
    n = struct.unpack("<I", data[80:84])[0]
    out = []
    for i in range(n):
        v = struct.unpack("<12f", data[84 + 50 * i:84 + 50 * i + 48])
        out.append((v[3:6], v[6:9], v[9:12]))
    return out


class InputIndex:
    def __init__(self, V, T, cell=2.0, tol=2e-5):
        self.V, self.T, self.cell, self.tol, self.grid, self.N = V, T, cell, tol, {}, []
        for i, t in enumerate(T):
            a, b, c = (V[x] for x in t)
            n = cross(sub(b, a), sub(c, a))
            ln = math.sqrt(dot(n, n)) or 1
            self.N.append((n[0] / ln, n[1] / ln, n[2] / ln))
            lo = [math.floor(min(a[k], b[k], c[k]) / cell) for k in range(3)]
            hi = [math.floor(max(a[k], b[k], c[k]) / cell) for k in range(3)]
            for x in range(lo[0], hi[0] + 1):
                for y in range(lo[1], hi[1] + 1):
                    for z in range(lo[2], hi[2] + 1):
                        self.grid.setdefault((x, y, z), []).append(i)

    def on_plane(self, i, P):
        a = self.V[self.T[i][0]]
        return all(abs(dot(sub(p, a), self.N[i])) <= self.tol for p in P)

    def inside(self, i, P):
        a, b, c = (self.V[x] for x in self.T[i])
        for p in P:
            for u, v in ((a, b), (b, c), (c, a)):
                e = sub(v, u)
                if dot(cross(e, sub(p, u)), self.N[i]) < -self.tol * math.sqrt(dot(e, e)):
                    return False
        return self.on_plane(i, P)

    def classify(self, P):
        g = tuple(sum(P[k][j] for k in range(3)) / 3 for j in range(3))
        cand = self.grid.get(tuple(math.floor(g[k] / self.cell) for k in range(3)), [])
        hit = [i for i in cand if self.inside(i, P)]
        if hit:
            corners = [self.V[x] for x in self.T[hit[0]]]
            kept = all(min(math.dist(p, c) for c in corners) < self.tol for p in P)
            return ("outer kept" if kept else "outer piece"), hit[0]
        for i in cand:
            if self.inside(i, [g]) and self.on_plane(i, P):
                return "outer flipped", i
        return "interface", None


def report(title, total, counts):
    small = sum(counts.values())
    print(f"{title}: {total} faces, {small} below 1 deg ({100 * small / total:.3f} %)")
    for (kind, inh), n in sorted(counts.items()):
        print(f"  {kind:14s} {'inherent' if inh else 'not inherent':13s} {n:6d} ({100 * n / total:.3f} %)")
    inherent = sum(n for (k, inh), n in counts.items() if inh)
    print(f"  without the inherent: {small - inherent} ({100 * (small - inherent) / total:.3f} %)")


def main(argv):
    if len(argv) < 3:
        sys.exit(__doc__)
    V, T, M = load_obj(argv[1])
    pid = patch_ids(V, T, M)
    sharp = sharp_corners(V, T, M, pid)
    counts = {}
    if argv[2] == "--input-only":
        for i, t in enumerate(T):
            P = [V[x] for x in t]
            an = angles(P)
            if min(an) < 1:
                inh = is_sharp(sharp, pid[i], P[an.index(min(an))])
                counts[("input", inh)] = counts.get(("input", inh), 0) + 1
        return report(argv[1], len(T), counts)
    index, total = InputIndex(V, T), 0
    for path in sorted(glob.glob(argv[2] + "/*.stl")):
        for P in read_stl(path):
            total += 1
            an = angles(P)
            if min(an) >= 1:
                continue
            kind, i = index.classify(P)
            inh = i is not None and is_sharp(sharp, pid[i], P[an.index(min(an))])
            counts[(kind, inh)] = counts.get((kind, inh), 0) + 1
    report(argv[2], total, counts)


if __name__ == "__main__":
    main(sys.argv)
