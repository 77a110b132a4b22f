#!/usr/bin/env python3
"""Writes the render-budget benchmark scene: a Cornell-like box (examples/cornell-box, walls,
two boxes and the ceiling light) with a grid of Stanford bunnies on its floor, as OBJ + MTL.

Each bunny is ../shared/scenes/bunny-raw/bunny.ply (69,451 triangles), scaled and placed on a
grid; `--copies N` sets how many (30 copies: 2.08 M triangles + the box's 36). Copies are
real triangles in the file, not instances: the archive then has N x 69k triangles to chunk,
sort and stream, which is what the out-of-core path must handle.

Usage: make_bunny_box.py OUT_DIR [--copies N] [--bunny PATH]   (writes OUT_DIR/scene.obj, .mtl)
Needs only the Python 3 standard library.
"""
import argparse
import math
import os
import struct
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
SOURCE = os.path.dirname(HERE)


def read_binary_ply(path):
    """Vertices (flat list of floats) and triangles (flat list of ints) of a binary
    little-endian PLY with float x,y,z vertices and uchar/int vertex_indices faces."""
    with open(path, "rb") as f:
        data = f.read()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode("ascii").splitlines()
    if "format binary_little_endian 1.0" not in header:
        sys.exit(f"{path}: only binary_little_endian PLY is supported")
    nv = nf = 0
    for line in header:
        w = line.split()
        if w[:2] == ["element", "vertex"]:
            nv = int(w[2])
        elif w[:2] == ["element", "face"]:
            nf = int(w[2])
    vertex_props = [l for l in header if l.startswith("property") and "list" not in l]
    if len(vertex_props) != 3:
        sys.exit(f"{path}: expected vertices with exactly x, y, z")
    verts = list(struct.unpack_from(f"<{3 * nv}f", data, end))
    off = end + 12 * nv
    tris = []
    for _ in range(nf):
        n = data[off]
        idx = struct.unpack_from(f"<{n}i", data, off + 1)
        off += 1 + 4 * n
        for k in range(1, n - 1):  # fan-triangulate
            tris.extend((idx[0], idx[k], idx[k + 1]))
    return verts, tris


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out_dir")
    ap.add_argument("--copies", type=int, default=30, help="bunnies on the floor (default 30: 2.08 M triangles)")
    ap.add_argument("--bunny", default=os.path.join(SOURCE, "..", "shared", "scenes", "bunny-raw", "bunny.ply"))
    a = ap.parse_args()
    if a.copies < 1:
        sys.exit("--copies must be >= 1")
    verts, tris = read_binary_ply(a.bunny)
    nv = len(verts) // 3
    lo = [min(verts[k::3]) for k in range(3)]
    hi = [max(verts[k::3]) for k in range(3)]

    # Grid on the floor (y = -1) of the [-1,1]^3 box, leaving the light's column free of
    # nothing in particular: the bunnies stand between and in front of the two boxes.
    cols = math.ceil(math.sqrt(a.copies * 1.2))
    rows = math.ceil(a.copies / cols)
    cell = 1.8 / max(cols, rows)
    size = max(hi[0] - lo[0], hi[2] - lo[2])
    scale = 0.9 * cell / size
    cx, cz = 0.5 * (lo[0] + hi[0]), 0.5 * (lo[2] + hi[2])

    os.makedirs(a.out_dir, exist_ok=True)
    box_obj = os.path.join(SOURCE, "examples", "cornell-box", "scene.obj")
    box_mtl = os.path.join(SOURCE, "examples", "cornell-box", "scene.mtl")
    with open(box_mtl) as f:
        mtl = f.read()
    with open(os.path.join(a.out_dir, "scene.mtl"), "w") as f:
        f.write(mtl.rstrip() + "\n\nnewmtl bunny\nKd 0.75 0.75 0.75\n")

    out = os.path.join(a.out_dir, "scene.obj")
    box_vertices = 0
    with open(out, "w") as f, open(box_obj) as src:
        f.write(f"# bench/make_bunny_box.py: the Cornell box + {a.copies} Stanford bunnies\n")
        for line in src:
            if line.startswith("v "):
                box_vertices += 1
            f.write(line)
        f.write("o bunnies\nusemtl bunny\n")
        base = box_vertices + 1  # OBJ indices are 1-based
        for c in range(a.copies):
            r, q = divmod(c, cols)
            ox = -0.9 + (q + 0.5) * cell
            oz = -0.9 + (r + 0.5) * cell
            yaw = 2.0 * math.pi * ((c * 0.6180339887) % 1.0)
            cs, sn = math.cos(yaw), math.sin(yaw)
            lines = []
            for i in range(nv):
                x = (verts[3 * i] - cx) * scale
                y = (verts[3 * i + 1] - lo[1]) * scale - 1.0
                z = (verts[3 * i + 2] - cz) * scale
                lines.append(f"v {ox + cs * x + sn * z:.6f} {y:.6f} {oz - sn * x + cs * z:.6f}\n")
            f.write("".join(lines))
            b = base + c * nv
            f.write("".join(f"f {tris[t] + b} {tris[t + 1] + b} {tris[t + 2] + b}\n" for t in range(0, len(tris), 3)))
    print(f"{out}: {a.copies} bunnies, {a.copies * len(tris) // 3 + 36} triangles")


if __name__ == "__main__":
    main()
