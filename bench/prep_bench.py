#!/usr/bin/env python3
"""Benchmark of `ooc-prep build`: scenes of about 1 M, 4 M and 16 M triangles.

For each scene this script measures, in the same run:
  * ooc-prep end to end and per step (the --json summary's time_s), as triangles per second;
  * the peak RSS of the ooc-prep process (its VmHWM) against its --host-budget, plus the peak of
    each step (VmRSS sampled every 50 ms from /proc, attributed to the steps by their times);
  * Embree's own in-core build of the same triangles at RTC_BUILD_QUALITY_HIGH
    (<build>/embree_commit_bench: rtcNewScene + rtcCommitScene), and the ratio of the two.

Scenes are generated (no numpy needed): the Stanford bunny (../shared/scenes/bunny-raw/bunny.ply,
69,451 triangles) subdivided twice by midpoint subdivision (1,111,216 triangles), instanced
1, 4 and 16 times on a grid through glTF nodes (1.1 M, 4.4 M, 17.8 M triangles; the importer
flattens the instances), on a floor with a downward-facing emissive quad above, written as .glb,
or with --format obj as the same triangles flattened into a Wavefront OBJ + MTL, or with
--format glb-flat as a .glb whose every instance is its own mesh (its vertices and indices in the
BIN chunk, which the importer reads from the file primitive by primitive).

  bench/prep_bench.py --build /work/build [--sizes 1,4,16] [--work /tmp/ooc-prep-bench]
                      [--format glb|glb-flat|obj] [--skip-embree] [--markdown docs/bench-prep.md-table.md]
                      [--prep NEW/ooc-prep] [--baseline OLD/ooc-prep]

The table goes to stdout (and, with --markdown, into that file). This is a benchmark, not a test.
"""
import argparse
import hashlib
import json
import math
import os
import pty
import re
import struct
import subprocess
import sys
import threading
import time
from array import array

HERE = os.path.dirname(os.path.abspath(__file__))
SOURCE = os.path.dirname(HERE)
BUNNY = os.path.join(SOURCE, "..", "shared", "scenes", "bunny-raw", "bunny.ply")
SPACING = 0.2  # grid pitch of the bunny instances (the bunny is 0.156 x 0.154 x 0.121 m)


# ---- scene generation -------------------------------------------------------------------------

def read_binary_ply(path):
    """Positions (flat float list) and triangles (flat int list) of a binary little-endian PLY
    with `float x, y, z` vertices and `uchar int vertex_indices` faces (the bunny's header)."""
    with open(path, "rb") as f:
        data = f.read()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode("ascii").split("\n")
    if "format binary_little_endian 1.0" not in header:
        sys.exit(f"{path}: not a binary little-endian PLY")
    nv = nf = 0
    for line in header:
        p = line.split()
        if p[:2] == ["element", "vertex"]:
            nv = int(p[2])
        elif p[:2] == ["element", "face"]:
            nf = int(p[2])
    positions = array("f")
    positions.frombytes(data[end:end + 12 * nv])
    if sys.byteorder != "little":
        positions.byteswap()
    faces = []
    off = end + 12 * nv
    for _ in range(nf):
        n = data[off]
        if n != 3:
            sys.exit(f"{path}: face with {n} vertices (expected triangles)")
        faces.extend(struct.unpack_from("<3i", data, off + 1))
        off += 1 + 12
    return positions, faces


def subdivide(positions, faces):
    """One level of midpoint subdivision: each triangle into four, edge midpoints shared."""
    pos = array("f", positions)
    mid = {}
    out = []

    def midpoint(a, b):
        key = (a, b) if a < b else (b, a)
        m = mid.get(key)
        if m is None:
            m = len(pos) // 3
            pos.extend(((pos[3 * a] + pos[3 * b]) * 0.5, (pos[3 * a + 1] + pos[3 * b + 1]) * 0.5,
                        (pos[3 * a + 2] + pos[3 * b + 2]) * 0.5))
            mid[key] = m
        return m

    for t in range(0, len(faces), 3):
        a, b, c = faces[t], faces[t + 1], faces[t + 2]
        ab, bc, ca = midpoint(a, b), midpoint(b, c), midpoint(c, a)
        out.extend((a, ab, ca, ab, b, bc, ca, bc, c, ab, bc, ca))
    return pos, out


def bounds(positions):
    lo = [min(positions[k::3]) for k in range(3)]
    hi = [max(positions[k::3]) for k in range(3)]
    return lo, hi


def write_glb(path, positions, faces, grid, flat=False):
    """The bunny mesh instanced on a grid x grid layout, a floor and an emitter, as .glb.
    With `flat`, every instance is its own mesh with its own (translated) vertices and indices in
    the buffer, as a scene of distinct objects is exported: the file holds every triangle.
    Returns (triangles, the ooc-prep camera flags that frame the grid)."""
    lo, hi = bounds(positions)
    extent = grid * SPACING
    x0, z0 = -0.5 * extent, -0.5 * extent
    floor_y = lo[1]
    top = floor_y + 0.6 * extent + 0.4
    floor = array("f", [x0 - 0.2, floor_y, z0 - 0.2, x0 + extent + 0.2, floor_y, z0 - 0.2,
                        x0 + extent + 0.2, floor_y, z0 + extent + 0.2, x0 - 0.2, floor_y, z0 + extent + 0.2])
    floor_idx = array("I", [0, 2, 1, 0, 3, 2])  # facing +y
    s = 0.3 * extent
    light = array("f", [-s, top, -s, s, top, -s, s, top, s, -s, top, s])
    light_idx = array("I", [0, 1, 2, 0, 2, 3])  # facing -y
    offsets = []
    for gz in range(grid):
        for gx in range(grid):
            offsets.append((x0 + (gx + 0.5) * SPACING - 0.5 * (lo[0] + hi[0]),
                            z0 + (gz + 0.5) * SPACING - 0.5 * (lo[2] + hi[2])))
    if flat:
        # Each instance's vertices moved by its translation in float, as the importer would.
        bunnies = []
        for dx, dz in offsets:
            moved = array("f", positions)
            moved[0::3] = array("f", [x + dx for x in positions[0::3]])
            moved[2::3] = array("f", [z + dz for z in positions[2::3]])
            bunnies += [moved, array("I", faces)]
    else:
        bunnies = [positions, array("I", faces)]
    blobs = bunnies + [floor, floor_idx, light, light_idx]
    for b in blobs:
        if sys.byteorder != "little":
            b.byteswap()
    views, accessors, binary, offset = [], [], bytearray(), 0
    for i, b in enumerate(blobs):
        raw = b.tobytes()
        views.append({"buffer": 0, "byteOffset": offset, "byteLength": len(raw),
                      "target": 34962 if i % 2 == 0 else 34963})
        binary += raw
        offset += len(raw)
        while offset % 4:
            binary += b"\0"
            offset += 1
        if i % 2 == 0:
            blo, bhi = bounds(b)
            accessors.append({"bufferView": i, "componentType": 5126, "count": len(b) // 3, "type": "VEC3",
                              "min": blo, "max": bhi})
        else:
            accessors.append({"bufferView": i, "componentType": 5125, "count": len(b), "type": "SCALAR"})
    meshes = [{"primitives": [{"attributes": {"POSITION": 2 * m}, "indices": 2 * m + 1,
                               "material": 1 if m == len(blobs) // 2 - 1 else 0}]}
              for m in range(len(blobs) // 2)]
    if flat:
        nodes = [{"mesh": m} for m in range(len(meshes))]
    else:
        nodes = [{"mesh": 0, "translation": [dx, 0.0, dz]} for dx, dz in offsets] + [{"mesh": 1}, {"mesh": 2}]
    doc = {
        "asset": {"version": "2.0", "generator": "ooc bench/prep_bench.py"},
        "extensionsUsed": ["KHR_materials_emissive_strength"],
        "scene": 0,
        "scenes": [{"nodes": list(range(len(nodes)))}],
        "nodes": nodes,
        "meshes": meshes,
        "materials": [
            {"pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.8, 0.8, 1], "metallicFactor": 0.0,
                                      "roughnessFactor": 1.0}},
            {"pbrMetallicRoughness": {"baseColorFactor": [0, 0, 0, 1], "metallicFactor": 0.0},
             "emissiveFactor": [1.0, 1.0, 1.0],
             "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 20.0}}}],
        "accessors": accessors,
        "bufferViews": views,
        "buffers": [{"byteLength": len(binary)}],
    }
    js = json.dumps(doc, separators=(",", ":")).encode()
    js += b" " * (-len(js) % 4)
    with open(path + ".part", "wb") as f:
        f.write(struct.pack("<4sII", b"glTF", 2, 12 + 8 + len(js) + 8 + len(binary)))
        f.write(struct.pack("<I4s", len(js), b"JSON") + js)
        f.write(struct.pack("<I4s", len(binary), b"BIN\0") + bytes(binary))
    os.replace(path + ".part", path)
    triangles = grid * grid * len(faces) // 3 + 4
    cy = floor_y + 0.08
    camera = ["--eye", f"0,{cy + 0.55 * extent + 0.1:.4f},{0.5 * extent + 0.9 * extent + 0.25:.4f}",
              "--target", f"0,{cy:.4f},0", "--up", "0,1,0", "--fov", "45"]
    return triangles, camera


def write_obj(path, positions, faces, grid):
    """The same scene as write_glb, flattened: every instance's vertices and faces written out
    (1-based indices), the bunnies and the floor with material `white` (Kd 0.8), the emitter with
    `light` (Ke 20, Kd 0), so that the light and the camera match the .glb. Returns
    (triangles, camera flags)."""
    lo, hi = bounds(positions)
    extent = grid * SPACING
    x0, z0 = -0.5 * extent, -0.5 * extent
    floor_y = lo[1]
    top = floor_y + 0.6 * extent + 0.4
    mtl = os.path.splitext(path)[0] + ".mtl"
    with open(mtl, "w") as f:
        f.write("newmtl white\nKd 0.8 0.8 0.8\nnewmtl light\nKd 0 0 0\nKe 20 20 20\n")
    nv = len(positions) // 3
    with open(path + ".part", "w") as f:
        f.write(f"# ooc bench/prep_bench.py: bunny x{grid * grid}\nmtllib {os.path.basename(mtl)}\nusemtl white\n")
        base = 0
        for gz in range(grid):
            for gx in range(grid):
                dx = x0 + (gx + 0.5) * SPACING - 0.5 * (lo[0] + hi[0])
                dz = z0 + (gz + 0.5) * SPACING - 0.5 * (lo[2] + hi[2])
                # The .glb's node translation is applied in double and rounded to float by the
                # importer; here the text carries 9 significant digits of the same sum.
                f.write("".join(f"v {positions[3 * i] + dx:.9g} {positions[3 * i + 1]:.9g} {positions[3 * i + 2] + dz:.9g}\n"
                                for i in range(nv)))
                f.write("".join(f"f {faces[t] + base + 1} {faces[t + 1] + base + 1} {faces[t + 2] + base + 1}\n"
                                for t in range(0, len(faces), 3)))
                base += nv
        fl = [(x0 - 0.2, z0 - 0.2), (x0 + extent + 0.2, z0 - 0.2), (x0 + extent + 0.2, z0 + extent + 0.2),
              (x0 - 0.2, z0 + extent + 0.2)]
        for x, z in fl:
            f.write(f"v {x:.9g} {floor_y:.9g} {z:.9g}\n")
        f.write(f"f {base + 1} {base + 3} {base + 2}\nf {base + 1} {base + 4} {base + 3}\n")  # facing +y
        s = 0.3 * extent
        f.write("usemtl light\n")
        for x, z in [(-s, -s), (s, -s), (s, s), (-s, s)]:
            f.write(f"v {x:.9g} {top:.9g} {z:.9g}\n")
        f.write(f"f {base + 5} {base + 6} {base + 7}\nf {base + 5} {base + 7} {base + 8}\n")  # facing -y
    os.replace(path + ".part", path)
    triangles = grid * grid * len(faces) // 3 + 4
    cy = floor_y + 0.08
    camera = ["--eye", f"0,{cy + 0.55 * extent + 0.1:.4f},{0.5 * extent + 0.9 * extent + 0.25:.4f}",
              "--target", f"0,{cy:.4f},0", "--up", "0,1,0", "--fov", "45"]
    return triangles, camera


# ---- measurement --------------------------------------------------------------------------------

def run_measured(cmd, timeout, stderr_tty=False, cpu_samples=None):
    """Runs cmd; returns (rc, stdout, stderr, wall_s, cpu_s, peak_rss_bytes, rss_samples[(t, bytes)]).
    With stderr_tty, the program's stderr is a pseudo-terminal, so its progress bars draw (log.h:
    only on a TTY) and come back in stderr.

    The peak is the program's own high-water mark (VmHWM of /proc/PID/status, which exec resets;
    read with the samples, so the last 50 ms may be missed), not wait4's ru_maxrss: that one also
    counts the forked copy of this Python process before the exec, which holds the subdivided
    mesh after a scene generation (about 190 MiB).

    cpu_samples, where given, gets (t, user + system seconds of the process so far) with each
    RSS sample (/proc/PID/stat, which counts every thread, the ended ones too)."""
    t0 = time.monotonic()
    if stderr_tty:
        master, slave = pty.openpty()
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=slave)
        os.close(slave)
    else:
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    samples = []
    hwm = [0]
    done = threading.Event()

    def sample():
        status = f"/proc/{proc.pid}/status"
        tick = os.sysconf("SC_CLK_TCK")
        while not done.is_set():
            try:
                if cpu_samples is not None:
                    with open(f"/proc/{proc.pid}/stat") as f:
                        fields = f.read().rsplit(")", 1)[1].split()
                    cpu_samples.append((time.monotonic() - t0, (int(fields[11]) + int(fields[12])) / tick))
                with open(status) as f:
                    for line in f:
                        if line.startswith("VmHWM:"):
                            hwm[0] = max(hwm[0], int(line.split()[1]) * 1024)
                        elif line.startswith("VmRSS:"):
                            samples.append((time.monotonic() - t0, int(line.split()[1]) * 1024))
                            break
            except OSError:
                break
            done.wait(0.05)

    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    out_chunks, err_chunks = [], []

    def read_tty():  # until EOF, or EIO once the program and its children have closed the terminal
        while True:
            try:
                b = os.read(master, 65536)
            except OSError:
                break
            if not b:
                break
            err_chunks.append(b)

    readers = [threading.Thread(target=lambda s, o: o.append(s.read()), args=(proc.stdout, out_chunks), daemon=True),
               threading.Thread(target=read_tty, daemon=True) if stderr_tty else
               threading.Thread(target=lambda s, o: o.append(s.read()), args=(proc.stderr, err_chunks), daemon=True)]
    for r in readers:
        r.start()
    deadline = t0 + timeout
    status, usage = None, None
    while True:
        pid, status, usage = os.wait4(proc.pid, os.WNOHANG)
        if pid == proc.pid:
            break
        if time.monotonic() > deadline:
            proc.kill()
            pid, status, usage = os.wait4(proc.pid, 0)
            status = None
            break
        time.sleep(0.05)
    wall = time.monotonic() - t0
    done.set()
    for r in readers:
        r.join(2.0 if stderr_tty else None)  # a grandchild may keep the terminal open
    if stderr_tty:
        os.close(master)
    proc.returncode = 0  # reaped by wait4: keep Popen from waiting again
    rc = -9 if status is None else os.waitstatus_to_exitcode(status)
    out = b"".join(out_chunks).decode(errors="replace")
    err = b"".join(err_chunks).decode(errors="replace")
    peak = max([hwm[0]] + [b for _, b in samples]) or usage.ru_maxrss * 1024
    return rc, out, err, wall, usage.ru_utime + usage.ru_stime, peak, samples


STEPS = ["import", "geometry", "lights", "samples", "cluster_samples", "partition", "pack", "write"]


def step_peaks(samples, time_s, wall):
    """Largest sampled RSS per step; steps are placed from the process start plus the startup
    time the summary does not count (wall - total)."""
    start = max(0.0, wall - time_s.get("total", wall))
    peaks, t = {}, start
    for step in STEPS:
        d = time_s.get(step, 0.0)
        inside = [b for (ts, b) in samples if t <= ts < t + d + 0.05]
        peaks[step] = max(inside) if inside else None
        t += d
    return peaks


def step_cpu(cpu_samples, time_s, wall):
    """CPU seconds (user + system, all threads) per step, from the samples at the steps' ends
    (placed as in step_peaks; each sample is within 50 ms of its time)."""
    start = max(0.0, wall - time_s.get("total", wall))

    def at(t):
        before = [c for (ts, c) in cpu_samples if ts <= t]
        return before[-1] if before else 0.0

    out, t = {}, start
    for step in STEPS:
        d = time_s.get(step, 0.0)
        out[step] = at(t + d) - at(t)
        t += d
    return out


def mib(b):
    return "-" if b is None else f"{b / 2**20:,.0f}"


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--build", default=os.path.join(SOURCE, "build"), help="build dir with ooc-prep, embree_commit_bench")
    ap.add_argument("--work", default="/tmp/ooc-prep-bench", help="scenes and archives go here")
    ap.add_argument("--sizes", default="1,4,16", help="instances of the 1.1 M-triangle bunny per scene")
    ap.add_argument("--host-budget", default="auto",
                    help="--host-budget for ooc-prep; auto: 1GiB for 1 instance, 256MiB beyond (sort spills)")
    ap.add_argument("--resolution", default="256x256")
    ap.add_argument("--vpls", default="100000")
    ap.add_argument("--timeout", type=float, default=900, help="seconds per ooc-prep run before it is killed")
    ap.add_argument("--prep-args", default="", help="extra ooc-prep flags, e.g. '--chunk-triangles 262144'")
    ap.add_argument("--keep", action="store_true", help="keep the archives")
    ap.add_argument("--format", choices=["glb", "glb-flat", "obj"], default="glb",
                    help="scene file format: glb (instanced), glb-flat (every instance its own mesh, "
                         "vertices and indices in the file) or obj (flattened)")
    ap.add_argument("--skip-embree", action="store_true", help="do not run embree_commit_bench")
    ap.add_argument("--prep", help="the ooc-prep executable (default <build>/ooc-prep), e.g. an older build")
    ap.add_argument("--baseline", help="another ooc-prep (e.g. a build of main) run on each scene before --prep, "
                                       "in the same invocation: rows labelled (baseline)")
    ap.add_argument("--markdown", help="also write the table to this file")
    ap.add_argument("--small", action="store_true",
                    help="instead of --sizes: the small-scene case of issue 17 (bunny-box, 69,487 triangles, "
                         "256x256 at --spp 9 --adaptive-spp, 1,000 VPLs, 1 bounce: accuracy_bench's rule), "
                         "--repeat times, alternating with --baseline")
    ap.add_argument("--repeat", type=int, default=5, help="runs of each binary with --small (the least time is kept)")
    ap.add_argument("--scene", help="instead of --sizes: prep this scene file (e.g. make_museum.py's museum.xml) "
                                    "with --prep-args, --repeat times, alternating with --baseline, every "
                                    "archive to the same path (its name is in the manifest) and checked "
                                    "byte for byte (sha256) against the first run's; a second table gives each step's CPU time "
                                    "(user + system of all threads, sampled from /proc every 50 ms)")
    ap.add_argument("--nice", type=int, default=None, help="run ooc-prep under nice -n N")
    args = ap.parse_args()
    if args.small:
        return small_scene(args)
    if args.scene:
        return given_scene(args)

    prep = args.prep or os.path.join(args.build, "ooc-prep")
    commit = os.path.join(args.build, "embree_commit_bench")
    for exe in ((prep,) if args.skip_embree else (prep, commit)) + ((args.baseline,) if args.baseline else ()):
        if not os.access(exe, os.X_OK):
            sys.exit(f"{exe}: not built (ninja -C {args.build} ooc-prep embree_commit_bench)")
    os.makedirs(args.work, exist_ok=True)

    results = []
    mesh = None
    for grid_n in [int(s) for s in args.sizes.split(",")]:
        grid = int(round(math.sqrt(grid_n)))
        if grid * grid != grid_n:
            sys.exit(f"--sizes: {grid_n} is not a square")
        ext = {"glb": "glb", "glb-flat": "flat.glb", "obj": "obj"}[args.format]
        scene = os.path.join(args.work, f"bunny-x{grid_n}.{ext}")
        sidecar = scene + ".json"  # the camera flags of a generated scene, for reruns
        if not (os.path.exists(scene) and os.path.exists(sidecar)):
            if mesh is None:
                t = time.monotonic()
                positions, faces = read_binary_ply(BUNNY)
                for _ in range(2):
                    positions, faces = subdivide(positions, faces)
                mesh = (positions, faces)
                print(f"subdivided the bunny to {len(faces) // 3:,} triangles in {time.monotonic() - t:.1f} s",
                      file=sys.stderr)
            if args.format == "obj":
                _, camera = write_obj(scene, mesh[0], mesh[1], grid)
            else:
                _, camera = write_glb(scene, mesh[0], mesh[1], grid, flat=args.format == "glb-flat")
            with open(sidecar, "w") as f:
                json.dump({"camera": camera}, f)
        with open(sidecar) as f:
            camera = json.load(f)["camera"]
        budget = args.host_budget if args.host_budget != "auto" else ("1GiB" if grid_n == 1 else "256MiB")
        out = os.path.join(args.work, f"bunny-x{grid_n}.ooc")
        # The baseline (--baseline, an older build) first, then this build's ooc-prep, then Embree:
        # back to back under the same load.
        rows = []
        for label, exe in ([("baseline", args.baseline)] if args.baseline else []) + [("", prep)]:
            cmd = [exe, "build", scene, "-o", out, "--json", "--host-budget", budget,
                   "--resolution", args.resolution, "--vpls", args.vpls] + camera + args.prep_args.split()
            print("running: " + " ".join(cmd), file=sys.stderr)
            rc, stdout, stderr, wall, cpu, peak, samples = run_measured(cmd, args.timeout)
            row = {"instances": grid_n, "label": label, "prep": exe, "scene": scene, "host_budget": budget,
                   "prep_args": args.prep_args, "rc": rc, "wall_s": wall,
                   "cpu_s": cpu, "peak_rss": peak, "log": stderr[-4000:]}
            m = re.search(r"\(SBVH ([0-9.]+) s\)", stderr)
            row["sbvh_s"] = float(m.group(1)) if m else None
            rows.append(row)
            if not args.keep:
                for p in (out, out + ".main.oocg"):
                    if os.path.exists(p):
                        os.remove(p)
            if rc != 0:
                print(f"ooc-prep failed (rc {rc}) after {wall:.0f} s:\n{stderr[-2000:]}", file=sys.stderr)
                continue
            summary = json.loads(stdout)
            row["summary"] = summary
            row["triangles"] = summary["geometry"]["triangles"]
            row["step_peak_rss"] = step_peaks(samples, summary["time_s"], wall)
            print(f"  ooc-prep{' (' + label + ')' if label else ''}: {wall:.1f} s wall, {cpu:.1f} s CPU, "
                  f"peak RSS {mib(peak)} MiB", file=sys.stderr)
        rc2, stdout2, stderr2, wall2, _, peak2, _ = (1, "", "skipped", 0, 0, 0, []) if args.skip_embree \
            else run_measured([commit, scene], args.timeout)
        if args.skip_embree:
            pass
        elif rc2 == 0:
            embree = json.loads(stdout2)
            for row in rows:
                row["embree"] = embree
                row["embree_peak_rss"] = peak2
            print(f"  embree HIGH commit: {embree['commit_s']:.1f} s wall, "
                  f"{embree['commit_cpu_s']:.1f} s CPU, peak RSS {mib(peak2)} MiB",
                  file=sys.stderr)
        else:
            print(f"embree_commit_bench failed (rc {rc2}):\n{stderr2[-2000:]}", file=sys.stderr)
        results.extend(rows)

    with open(os.path.join(args.work, f"results-{args.format}-{args.sizes.replace(',', '-')}.json"), "w") as f:
        json.dump(results, f, indent=2)
    emit_table(format_table(results), args.markdown)


# The target case of issue 17: bench/accuracy_bench.py --res 256 --scenes bunny-box, its rule at 1 k VPLs.
SMALL_CAMERA = ["--eye", "0,0,3.9", "--target", "0,0,2.9", "--up", "0,1,0", "--fov", "39.3077",
                "--fov-axis", "smaller"]
SMALL_FLAGS = ["--resolution", "256x256", "--spp", "9", "--adaptive-spp", "--vpls", "1000", "--bounces", "1"]
SMALL_STEPS = STEPS[:4] + ["primary_rays"] + STEPS[4:]


def ratio_table(title, cols, headings, labels, values, fmt):
    """A markdown table of `values[label][col]` (and its 'peak' RSS) per label, with the row
    baseline / this build where both labels are there."""
    lines = [f"| {title} | " + " | ".join(headings.get(c, c) for c in cols) + " | peak RSS MiB |",
             "|---|" + "---:|" * (len(cols) + 1)]
    for label in labels:
        b = values[label]
        lines.append(f"| {label} | " + " | ".join(fmt.format(b.get(c, 0)) for c in cols) + f" | {mib(b['peak'])} |")
    if "baseline" in values and "this build" in values:
        o, n = values["baseline"], values["this build"]
        lines.append("| baseline / this build | " + " | ".join(
            f"{o.get(c, 0) / n[c]:.2f}x" if n.get(c) else "-" for c in cols) + " | |")
    return lines


def small_scene(args):
    """Preps the bunny-box --repeat times with each binary (baseline and this build alternating, so
    both see the same load) and prints, per binary, the least wall and CPU time and each step's
    least time (the --json summary's time_s), and the ratios."""
    scene_dir = os.path.join(args.work, "bunny-box")
    scene = os.path.join(scene_dir, "scene.obj")
    if not os.path.exists(scene):
        subprocess.run([sys.executable, os.path.join(HERE, "make_bunny_box.py"), scene_dir, "--copies", "1",
                        "--bunny", BUNNY], check=True, stdout=subprocess.DEVNULL)
    prep = args.prep or os.path.join(args.build, "ooc-prep")
    binaries = ([("baseline", args.baseline)] if args.baseline else []) + [("this build", prep)]
    best = {label: {} for label, _ in binaries}
    runs = {label: [] for label, _ in binaries}
    for k in range(args.repeat):
        for label, exe in binaries:
            out = os.path.join(args.work, "bunny-box.ooc")
            cmd = [exe, "build", scene, "-o", out, "--json"] + SMALL_CAMERA + SMALL_FLAGS + args.prep_args.split()
            rc, stdout, stderr, wall, cpu, peak, _ = run_measured(cmd, args.timeout)
            if rc != 0:
                sys.exit(f"{exe} failed (rc {rc}):\n{stderr[-2000:]}")
            t = json.loads(stdout)["time_s"]
            runs[label].append({"wall_s": wall, "cpu_s": cpu, "time_s": t})
            b = best[label]
            for key, v in [("wall_s", wall), ("cpu_s", cpu), ("peak", peak)] + list(t.items()):
                b[key] = min(b.get(key, v), v) if key != "peak" else max(b.get(key, 0), v)
            print(f"  run {k + 1} {label}: prep {t['total']:.3f} s (process {wall:.3f} s wall, {cpu:.3f} s CPU)",
                  file=sys.stderr)
    with open(os.path.join(args.work, "results-small.json"), "w") as f:
        json.dump(runs, f, indent=2)
    cols = ["total", "wall_s", "cpu_s"] + SMALL_STEPS
    lines = ratio_table("bunny-box 256², 9 spp adaptive, 1 k VPLs", cols,
                        {"total": "prep (time_s.total)", "wall_s": "process wall", "cpu_s": "process CPU"},
                        [label for label, _ in binaries], best, "{:.3f}")
    emit_table("\n".join(lines), args.markdown)


def emit_table(table, markdown):
    """Prints a mode's table, and writes it to --markdown where one is given."""
    print(table)
    if markdown:
        with open(markdown, "w") as f:
            f.write(table + "\n")


def sha256_of(path):
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 24), b""):
            h.update(block)
    return h.hexdigest()


def given_scene(args):
    """Preps --scene --repeat times with each binary (baseline and this build alternating, so both
    see the same load), each archive and graph file written to the same path, hashed and removed.
    Prints per run and per binary (mean of the runs) the process wall and CPU time, the peak RSS,
    each step's time_s, the ratios baseline / this build, and whether every archive and graph file
    was byte-identical to the first run's."""
    prep = args.prep or os.path.join(args.build, "ooc-prep")
    binaries = ([("baseline", args.baseline)] if args.baseline else []) + [("this build", prep)]
    os.makedirs(args.work, exist_ok=True)
    out = os.path.join(args.work, "scene.ooc")
    runs = {label: [] for label, _ in binaries}
    hashes = []
    for k in range(args.repeat):
        for label, exe in binaries:
            cmd = ([] if args.nice is None else ["nice", "-n", str(args.nice)]) + \
                  [exe, "build", args.scene, "-o", out, "--json"] + args.prep_args.split()
            print("running: " + " ".join(cmd), file=sys.stderr)
            cpu_samples = []
            rc, stdout, stderr, wall, cpu, peak, rss = run_measured(cmd, args.timeout, cpu_samples=cpu_samples)
            if rc != 0:
                sys.exit(f"{exe} failed (rc {rc}):\n{stderr[-2000:]}")
            summary = json.loads(stdout)
            cpu_steps = step_cpu(cpu_samples, summary["time_s"], wall)
            peaks = step_peaks(rss, summary["time_s"], wall)
            digest = (sha256_of(out), sha256_of(out + ".main.oocg"))
            hashes.append((label, k, digest))
            for p in (out, out + ".main.oocg"):
                os.remove(p)
            m = re.search(r"\(SBVH ([0-9.]+) s", stderr)
            runs[label].append({"wall_s": wall, "cpu_s": cpu, "peak_rss": peak, "time_s": summary["time_s"],
                                "sbvh_s": float(m.group(1)) if m else None, "sha256": digest,
                                "cpu_steps": cpu_steps, "step_peak_rss": peaks,
                                "sort_runs": summary["geometry"]["sort_runs"],
                                "chunks": summary["geometry"]["chunks"],
                                "light_cache": summary["lights"]["cache"]})
            print(f"  run {k + 1} {label}: {wall:.1f} s wall, {cpu:.1f} s CPU, peak RSS {mib(peak)} MiB, "
                  f"steps " + ", ".join(f"{s} {summary['time_s'].get(s, 0):.1f}" for s in STEPS) +
                  "; CPU " + ", ".join(f"{s} {cpu_steps[s]:.1f}" for s in STEPS) +
                  "; peak RSS MiB " + ", ".join(f"{s} {mib(peaks[s])}" for s in STEPS) +
                  f"; archive sha256 {digest[0][:16]}", file=sys.stderr)
    with open(os.path.join(args.work, "results-scene.json"), "w") as f:
        json.dump({"scene": args.scene, "prep_args": args.prep_args, "runs": runs}, f, indent=2)
    cols = ["wall_s", "cpu_s"] + STEPS + ["total"]
    mean = {}
    for label, _ in binaries:
        rs = runs[label]
        mean[label] = {c: sum((r[c] if c in ("wall_s", "cpu_s") else r["time_s"].get(c, 0.0)) for r in rs) / len(rs)
                       for c in cols}
        mean[label]["peak"] = max(r["peak_rss"] for r in rs)
    lines = ratio_table(f"{os.path.basename(args.scene)}, mean of {args.repeat}", cols,
                        {"wall_s": "process wall s", "cpu_s": "process CPU s", "total": "time_s.total"},
                        [label for label, _ in binaries], mean, "{:.1f}")
    cpu_mean = {label: {c: sum(r["cpu_steps"][c] for r in runs[label]) / len(runs[label]) for c in STEPS}
                for label, _ in binaries}
    for label, _ in binaries:
        cpu_mean[label]["peak"] = mean[label]["peak"]
    lines.append("")
    lines += ratio_table(f"CPU s per step (user + system, /proc sampled), mean of {args.repeat}", STEPS, {},
                         [label for label, _ in binaries], cpu_mean, "{:.1f}")
    same = all(h[2] == hashes[0][2] for h in hashes)
    lines.append("")
    lines.append(f"archives and graph files of all {len(hashes)} runs byte-identical: {'yes' if same else 'NO'}")
    emit_table("\n".join(lines), args.markdown)


def name(r):
    return f"bunny x{r['instances']}" + (f" ({r['label']})" if r.get("label") else "")


def format_table(results):
    lines = []
    ok = [r for r in results if r["rc"] == 0]
    lines.append("| scene | triangles | host budget | sort runs (tri / VPL) | ooc-prep wall s | ooc-prep CPU s "
                 "| Mtri/s end to end (wall) | peak RSS MiB | Embree HIGH commit wall s | commit CPU s "
                 "| Embree peak RSS MiB | prep / Embree wall | prep / Embree CPU | SBVH s / Embree wall |")
    lines.append("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in results:
        if r["rc"] != 0:
            lines.append(f"| {name(r)} | - | {r['host_budget']} | - | failed (rc {r['rc']}) after "
                         f"{r['wall_s']:.0f} s | {r['cpu_s']:.0f} | - | {mib(r['peak_rss'])} | - | - | - | - | - | - |")
            continue
        s = r["summary"]
        n = r["triangles"]
        total = s["time_s"]["total"]
        e = r.get("embree")
        cells = ["-"] * 6
        if e:
            cells = [f"{e['commit_s']:.2f}", f"{e['commit_cpu_s']:.2f}", mib(r.get("embree_peak_rss")),
                     f"{total / e['commit_s']:.1f}x", f"{r['cpu_s'] / e['commit_cpu_s']:.1f}x",
                     f"{r['sbvh_s'] / e['commit_s']:.1f}x" if r.get("sbvh_s") else "-"]
        lines.append(f"| {name(r)} | {n:,} | {r['host_budget']} | "
                     f"{s['geometry']['sort_runs']} / {s['lights']['sort_runs']} | {total:.1f} | {r['cpu_s']:.1f} | "
                     f"{n / total / 1e6:.3f} | {mib(r['peak_rss'])} | " + " | ".join(cells) + " |")
    lines.append("")
    lines.append("Per step: seconds (Mtri/s = triangles / step seconds) and peak sampled RSS in MiB.")
    lines.append("")
    lines.append("| scene | " + " | ".join(STEPS) + " | in geometry: SBVH s; in samples: primary rays s |")
    lines.append("|---|" + "---:|" * (len(STEPS) + 1))
    for r in ok:
        s, n = r["summary"], r["triangles"]
        rays = s["time_s"].get("primary_rays")
        inner = (f"{r['sbvh_s']:.2f}" if r.get("sbvh_s") is not None else "-") + "; " + \
                (f"{rays:.2f}" if rays is not None else "-")
        cells = []
        for step in STEPS:
            d = s["time_s"].get(step, 0.0)
            rate = f"{n / d / 1e6:.2f}" if d > 0 else "-"
            cells.append(f"{d:.2f} s ({rate}) {mib(r['step_peak_rss'].get(step))}")
        lines.append(f"| {name(r)} | " + " | ".join(cells) + f" | {inner} |")
    lines.append("")
    lines.append("| scene | geometry chunks | SBVH refs / tri | VPLs | light chunks | samples | submatrices "
                 "| mesh blocks | light blocks | archive MiB |")
    lines.append("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in ok:
        s, n = r["summary"], r["triangles"]
        v = s["view"]
        lines.append(f"| {name(r)} | {s['geometry']['chunks']} | "
                     f"{s['geometry']['references'] / n:.3f} | {s['lights']['vpls']:,} | {s['lights']['chunks']} | "
                     f"{v['samples']:,} | {v['submatrices']:,} | {v['mesh_blocks']} | {v['light_blocks']} | "
                     f"{mib(s['archive_bytes'])} |")
    return "\n".join(lines)


if __name__ == "__main__":
    main()
