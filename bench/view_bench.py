#!/usr/bin/env python3
"""What adding a camera to an archive costs against a whole prep, side by side in one run.

Writes the 30-bunny Cornell box (bench/make_bunny_box.py), preps it (`ooc-prep build`, the
README camera), adds a second camera with `ooc-prep view`, and preps the scene again with that
second camera as its only view. Prints the seconds (wall, and process CPU) of each, their
ratio, the archive bytes `view` appended, and checks that the added view's chunks (view chunk,
light blocks, mesh blocks) and graph file are byte-identical to the second build's, and that
every byte of the first archive but its 64-byte header is unchanged. With --render it also
renders the added view and the second build's view with ooc-shade and compares the EXRs
byte for byte (minutes on lavapipe).

Usage: view_bench.py BUILD_DIR [--work DIR] [--copies 30] [--vpls 1000000] [--resolution 128]
                     [--render] [--markdown FILE]
Needs only the Python 3 standard library and the built ooc-prep (and ooc-shade for --render).
"""
import argparse
import hashlib
import json
import os
import resource
import struct
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
CAMERA = ["--eye", "0,0,3.9", "--target", "0,0,2.9", "--up", "0,1,0", "--fov", "39.3077", "--fov-axis", "smaller"]
SIDE = ["--eye", "0.6,0.35,3.4", "--target", "-0.15,-0.2,0", "--up", "0,1,0", "--fov", "45", "--fov-axis", "smaller"]


def run(cmd):
    """Runs cmd; returns (wall s, child CPU s, stdout)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.monotonic()
    p = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    wall = time.monotonic() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if p.returncode != 0:
        sys.exit(f"{' '.join(cmd)} failed ({p.returncode}):\n{p.stderr[-3000:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, p.stdout


def chunks(path):
    """{(kind, id): payload sha1} and the manifest of an archive (docs/format.md section 1)."""
    with open(path, "rb") as f:
        head = f.read(64)
        count, = struct.unpack_from("<I", head, 12)
        _, index_offset = struct.unpack_from("<QQ", head, 32)
        f.seek(index_offset)
        index = f.read(72 * count)
        out, manifest = {}, None
        for i in range(count):
            kind, _, cid, desc, nbytes = struct.unpack_from("<IIQQQ", index, 72 * i)
            f.seek((desc & ((1 << 56) - 1)) + 64)
            payload = f.read(nbytes)
            out[(kind, cid)] = hashlib.sha1(payload).hexdigest()
            if kind == 1:
                manifest = json.loads(payload)
    return out, manifest


def sha1(path):
    with open(path, "rb") as f:
        return hashlib.sha1(f.read()).hexdigest()


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("build_dir")
    ap.add_argument("--work", default="/tmp/ooc-view-bench")
    ap.add_argument("--copies", type=int, default=30)
    ap.add_argument("--vpls", type=int, default=1_000_000)
    ap.add_argument("--resolution", type=int, default=128)
    ap.add_argument("--render", action="store_true", help="render both views and compare the EXRs")
    ap.add_argument("--markdown", help="write the result table here too")
    a = ap.parse_args()
    prep = os.path.join(a.build_dir, "ooc-prep")
    shade = os.path.join(a.build_dir, "ooc-shade")
    os.makedirs(a.work, exist_ok=True)
    scene_dir = os.path.join(a.work, f"bunnies{a.copies}")
    scene = os.path.join(scene_dir, "scene.obj")
    if not os.path.exists(scene):
        run([sys.executable, os.path.join(HERE, "make_bunny_box.py"), scene_dir, "--copies", str(a.copies)])
    res = ["--resolution", f"{a.resolution}x{a.resolution}", "--vpls", str(a.vpls), "--bounces", "1"]
    first = os.path.join(a.work, "first.ooc")
    second = os.path.join(a.work, "second.ooc")

    build_wall, build_cpu, out = run([prep, "build", scene, "-o", first, *CAMERA, *res, "--json"])
    build = json.loads(out)
    with open(first, "rb") as f:
        before = f.read()
    view_wall, view_cpu, out = run([prep, "view", first, "--view", "side", *SIDE, "--json"])
    view = json.loads(out)
    with open(first, "rb") as f:
        after = f.read()
    second_wall, second_cpu, _ = run([prep, "build", scene, "-o", second, *SIDE, *res, "--view", "side"])

    # The added view against the build with its camera, chunk by chunk.
    ca, ma = chunks(first)
    cb, mb = chunks(second)
    va = next(v for v in ma["views"] if v["name"] == "side")
    vb = mb["views"][0]
    same = ca[(7, va["view_chunk"])] == cb[(7, 0)]
    same &= va["light_blocks"] == vb["light_blocks"] and va["mesh_blocks"] == vb["mesh_blocks"]
    same &= all(ca[(9, va.get("light_block_first", 0) + i)] == cb[(9, i)] for i in range(vb["light_blocks"]))
    same &= all(ca[(8, va.get("mesh_block_first", 0) + i)] == cb[(8, i)] for i in range(vb["mesh_blocks"]))
    same &= sha1(os.path.join(a.work, va["graph_file"])) == sha1(os.path.join(a.work, vb["graph_file"]))
    untouched = after[64:len(before)] == before[64:]

    rows = [
        ("ooc-prep build (first camera)", build_wall, build_cpu),
        ("ooc-prep view (second camera)", view_wall, view_cpu),
        ("ooc-prep build (second camera)", second_wall, second_cpu),
    ]
    steps = view["views"][0]["time_s"]
    lines = [
        f"Scene: {a.copies} bunnies in the Cornell box, {build['geometry']['triangles']:,} triangles in "
        f"{build['geometry']['chunks']} chunks, {build['lights']['vpls']:,} VPLs, {a.resolution}x{a.resolution}, "
        f"--bounces 1; archive {len(before) / 2**20:.1f} MiB, `view` appended {(len(after) - len(before)) / 2**20:.1f} MiB",
        "",
        "| run | wall s | CPU s | wall / build |",
        "|---|---:|---:|---:|",
    ]
    for name, wall, cpu in rows:
        lines.append(f"| {name} | {wall:.2f} | {cpu:.2f} | {wall / build_wall:.3f} |")
    lines += [
        "",
        "`view` per step (s): read archive " + f"{view['time_s']['read_archive']:.2f}, "
        + ", ".join(f"{k} {v:.2f}" for k, v in steps.items())
        + f", commit {view['time_s']['commit']:.2f}; build per step (s): "
        + ", ".join(f"{k} {v:.2f}" for k, v in build["time_s"].items()),
        "",
        f"added view's chunks and graph file identical to the second build's: {'yes' if same else 'NO'}; "
        f"first archive's bytes after its header unchanged: {'yes' if untouched else 'NO'}",
    ]
    if a.render:
        env = dict(os.environ, XDG_RUNTIME_DIR=os.environ.get("XDG_RUNTIME_DIR", "/tmp"))
        ea, eb = os.path.join(a.work, "first-side.exr"), os.path.join(a.work, "second-side.exr")
        for archive, exr in ((first, ea), (second, eb)):
            p = subprocess.run([shade, "render", archive, "--view", "side", "-o", exr], env=env,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            if p.returncode != 0:
                sys.exit(f"ooc-shade render failed:\n{p.stderr[-3000:]}")
        lines.append(f"EXRs of the added view and the second build byte-identical: {'yes' if sha1(ea) == sha1(eb) else 'NO'}")
    text = "\n".join(lines)
    print(text)
    if a.markdown:
        with open(a.markdown, "w") as f:
            f.write(text + "\n")
    if not (same and untouched):
        sys.exit(1)


if __name__ == "__main__":
    main()
