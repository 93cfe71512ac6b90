#!/usr/bin/env python3
"""KiCad 3D model (VRML 2.0, as Debian's kicad-packages3d ships it) -> OBJ + MTL.

    bench/kicad_to_obj.py MODEL.wrl OUT.obj [--scale 2.54] [--size-mm S]

KiCad's StepUp VRML files hold a list of `Shape` nodes, each one face patch of
the part's solids (an IndexedFaceSet with its own copy of the corner points)
with one material: the first Shapes only DEFine the materials, the later ones
carry geometry and a material (USE NAME, or an inline Material whose
diffuseColor names it). The converter:

1. reads every Shape with geometry, in file order; a polygon with more than
   three corners is fanned from its first corner;
2. scales by --scale (KiCad's VRML unit is 0.1 inch = 2.54 mm), or with
   --size-mm uniformly to that longest bounding-box side, centred (the
   benchmark prints every model at 100 mm, as bench/prepare_inputs does);
3. welds corners whose coordinates agree to 1e-6 mm after rounding (the
   patches of one solid repeat their shared corners with the same digits),
   so that touching patches become one closed surface: every solid whose
   patches meet edge to edge is one closed solid, its patches' materials its
   labels;
4. drops faces that collapse (two corners welded together) and exact
   duplicate faces;
5. writes OBJ with `usemtl` per material (materials in order of first use)
   and the MTL with each material's diffuse colour.

Shapes that only touch at faces without sharing their corners, or that
overlap, are not merged here: the result then fails volseg's validation
(open edges, or SELF_INTERSECTION / NESTED_COMPONENTS) and that model is
not used (bench/README.md lists the models chosen and why). Deterministic:
the same file gives the same bytes.
"""
import argparse
import re
import sys

NUM = r"[-+0-9.eE]+"


def materials_and_shapes(text):
    """Yields (material name, diffuse rgb, points, faces) per Shape with geometry."""
    defs = {}
    for m in re.finditer(r"DEF\s+(\S+)\s+Material\s*\{([^}]*)\}", text):
        rgb = re.search(r"diffuseColor\s+(%s)\s+(%s)\s+(%s)" % (NUM, NUM, NUM), m.group(2))
        defs[m.group(1)] = tuple(float(x) for x in rgb.groups()) if rgb else (0.8, 0.8, 0.8)
    # Split at each "Shape {" (the files put every Shape at the top level).
    starts = [m.start() for m in re.finditer(r"\bShape\s*\{", text)] + [len(text)]
    for a, b in zip(starts, starts[1:]):
        block = text[a:b]
        ci = re.search(r"coordIndex\s*\[([^\]]*)\]", block)
        pts = re.search(r"point\s*\[([^\]]*)\]", block)
        if not ci or not pts:
            continue
        use = re.search(r"material\s+USE\s+(\S+)", block)
        dfn = re.search(r"material\s+DEF\s+(\S+)\s+Material", block)
        if use or dfn:
            name = (use or dfn).group(1)
            rgb = defs.get(name, (0.8, 0.8, 0.8))
        else:
            c = re.search(r"diffuseColor\s+(%s)\s+(%s)\s+(%s)" % (NUM, NUM, NUM), block)
            rgb = tuple(float(x) for x in c.groups()) if c else (0.8, 0.8, 0.8)
            name = "rgb-%02x%02x%02x" % tuple(int(round(255 * v)) for v in rgb)
        coords = [float(x) for x in re.findall(NUM, pts.group(1))]
        points = [tuple(coords[i:i + 3]) for i in range(0, len(coords) - 2, 3)]
        idx = [int(x) for x in re.findall(r"-?\d+", ci.group(1))]
        faces, poly = [], []
        for i in idx + [-1]:
            if i >= 0:
                poly.append(i)
                continue
            for k in range(1, len(poly) - 1):
                faces.append((poly[0], poly[k], poly[k + 1]))
            poly = []
        yield name, rgb, points, faces


def convert(text, scale):
    key_of, positions = {}, []
    mats, faces, seen = [], [], set()
    for name, rgb, points, tris in materials_and_shapes(text):
        if name not in [m[0] for m in mats]:
            mats.append((name, rgb))
        label = [m[0] for m in mats].index(name)
        ids = []
        for p in points:
            q = tuple(round(c * scale, 6) for c in p)
            if q not in key_of:
                key_of[q] = len(positions)
                positions.append(q)
            ids.append(key_of[q])
        for t in tris:
            if max(t) >= len(ids):
                raise ValueError("coordIndex %d beyond %d points in material %s" % (max(t), len(ids), name))
            v = (ids[t[0]], ids[t[1]], ids[t[2]])
            if len(set(v)) < 3:
                continue
            k = tuple(sorted(v))
            if k in seen:
                continue
            seen.add(k)
            faces.append((v, label))
    return positions, mats, faces


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("wrl")
    ap.add_argument("obj")
    ap.add_argument("--scale", type=float, default=2.54, help="mm per VRML unit (KiCad: 2.54)")
    ap.add_argument("--size-mm", type=float, default=0, help="scale to this longest side, centred")
    a = ap.parse_args()
    with open(a.wrl, encoding="utf-8", errors="replace") as f:
        text = f.read()
    positions, mats, faces = convert(text, a.scale)
    if a.size_mm > 0 and positions:
        lo = [min(p[k] for p in positions) for k in range(3)]
        hi = [max(p[k] for p in positions) for k in range(3)]
        s = a.size_mm / max(h - l for h, l in zip(hi, lo))
        c = [(h + l) / 2 for h, l in zip(hi, lo)]
        # Welded at the file's own scale first, so scaling never merges corners.
        positions = [tuple(round((p[k] - c[k]) * s, 6) for k in range(3)) for p in positions]
    if not faces:
        sys.exit("kicad_to_obj: no faces in %s" % a.wrl)
    mtl = re.sub(r"\.obj$", "", a.obj) + ".mtl"
    with open(mtl, "w") as f:
        for name, rgb in mats:
            f.write("newmtl %s\nKd %.6f %.6f %.6f\n\n" % ((name,) + rgb))
    with open(a.obj, "w") as f:
        f.write("# %s, converted by bench/kicad_to_obj.py\nmtllib %s\n" % (a.wrl, mtl.split("/")[-1]))
        for p in positions:
            f.write("v %.6f %.6f %.6f\n" % p)
        current = None
        for (i, j, k), label in sorted(faces, key=lambda fl: fl[1]):
            if label != current:
                f.write("usemtl %s\n" % mats[label][0])
                current = label
            f.write("f %d %d %d\n" % (i + 1, j + 1, k + 1))
    print("%s: %d vertices, %d faces, %d materials" % (a.obj, len(positions), len(faces), len(mats)))


if __name__ == "__main__":
    main()
