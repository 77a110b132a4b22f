#!/usr/bin/env python3
"""Render-budget benchmark: how much slower is out-of-core rendering than in-core?

Generates the bench scene (bench/make_bunny_box.py: Stanford bunnies in the Cornell box; 30
copies = 2.08 M triangles), preps it once (`ooc-prep build`, --vpls 1000000 at 512x512 by
default), then renders that one archive in the same invocation:

  - in core: a --device-budget far above the archive (--incore-factor x its block bytes);
  - at 1/2, 1/4, 1/8 and 1/16 of the archive's block bytes (the payload bytes of its light
    blocks and geometry chunks, from `ooc-prep inspect --json`).

and prints a table of time and bytes uploaded as ratios to the in-core run, with block loads,
evictions, the device peak, the I/O hidden behind compute and the image difference to the
in-core image (`ooc-shade compare`). A budget that cannot hold the largest vertex is reported
as such (exit code 5 and the size the renderer says it needs). The target: at most 1.25x the
in-core time at 1/8.

Usage:
  bench/render_budget_bench.py BUILD_DIR [--work DIR] [--scale S] [--copies N] [--vpls N]
                               [--resolution N] [--fractions 2,4,8,16] [--markdown FILE]

--scale S multiplies the bunny copies and the VPL count (e.g. 0.1 for a quick run); the
resolution stays unless --resolution is given. Needs only Python 3 and the two built
executables (BUILD_DIR/ooc-prep, BUILD_DIR/ooc-shade).
"""
import argparse
import json
import os
import platform
import re
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
CAMERA = ["--eye", "0,0,3.9", "--target", "0,0,2.9", "--up", "0,1,0", "--fov", "39.3077", "--fov-axis", "smaller"]


def mib(b):
    return f"{b / 2**20:.1f} MiB"


def run(cmd, **kw):
    t = time.monotonic()
    p = subprocess.run(cmd, capture_output=True, text=True, **kw)
    return p, time.monotonic() - t


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("build_dir")
    ap.add_argument("--work", default="/tmp/ooc-render-budget-bench", help="scene, archive and images go here")
    ap.add_argument("--scale", type=float, default=1.0, help="multiplies --copies and --vpls (default 1)")
    ap.add_argument("--copies", type=int, default=30, help="bunnies (69,451 triangles each; default 30 = 2.08 M)")
    ap.add_argument("--vpls", type=int, default=1_000_000)
    ap.add_argument("--resolution", type=int, default=512)
    ap.add_argument("--bounces", type=int, default=1)
    ap.add_argument("--prep-budget", default="512MiB", help="ooc-prep --device-budget (what a submatrix must fit)")
    ap.add_argument("--chunk-triangles", default=None, help="ooc-prep --chunk-triangles (default: prep's)")
    ap.add_argument("--block-bytes", default=None, help="ooc-prep --block-bytes (default: prep's)")
    ap.add_argument("--chunk-vpls", default=None, help="ooc-prep --chunk-vpls (default: prep's)")
    ap.add_argument("--fractions", default="2,4,8,16", help="budgets as 1/F of the archive's block bytes")
    ap.add_argument("--incore-factor", type=float, default=8.0,
                    help="in-core budget = this x the block bytes (each submatrix loads its own copy of its light block)")
    ap.add_argument("--strategy", default="naive1")
    ap.add_argument("--reprep", action="store_true", help="prep again even if the archive exists")
    ap.add_argument("--markdown", help="also write the result table (markdown) to this file")
    a = ap.parse_args()

    prep = os.path.join(a.build_dir, "ooc-prep")
    shade = os.path.join(a.build_dir, "ooc-shade")
    for exe in (prep, shade):
        if not os.access(exe, os.X_OK):
            sys.exit(f"{exe}: not found (build the ooc-prep and ooc-shade targets first)")
    copies = max(1, round(a.copies * a.scale))
    vpls = max(1000, round(a.vpls * a.scale))
    os.makedirs(a.work, exist_ok=True)
    env = dict(os.environ)
    env.setdefault("XDG_RUNTIME_DIR", "/tmp")

    prep_extra = []
    for flag, value in (("--chunk-triangles", a.chunk_triangles), ("--block-bytes", a.block_bytes),
                        ("--chunk-vpls", a.chunk_vpls)):
        if value:
            prep_extra += [flag, str(value)]
    tag = f"b{copies}_v{vpls}_r{a.resolution}_k{a.bounces}_p{a.prep_budget}" + "".join(
        "_" + str(v) for v in prep_extra[1::2])
    scene_dir = os.path.join(a.work, f"scene_{copies}")
    scene = os.path.join(scene_dir, "scene.obj")
    archive = os.path.join(a.work, tag + ".ooc")
    if not os.path.exists(scene):
        p, s = run([sys.executable, os.path.join(HERE, "make_bunny_box.py"), scene_dir, "--copies", str(copies)])
        if p.returncode:
            sys.exit(p.stderr)
        print(p.stdout.strip(), f"({s:.1f} s)", flush=True)
    prep_s = None
    if a.reprep or not os.path.exists(archive):
        cmd = [prep, "build", scene, "-o", archive, *CAMERA, "--resolution", f"{a.resolution}x{a.resolution}",
               "--vpls", str(vpls), "--bounces", str(a.bounces), "--device-budget", a.prep_budget, *prep_extra]
        print("prep:", " ".join(cmd), flush=True)
        p, prep_s = run(cmd, env=env)
        if p.returncode:
            sys.exit(f"ooc-prep failed ({p.returncode}):\n{p.stderr}")
        print(f"  {prep_s:.1f} s; " + (p.stderr.strip().splitlines() or [""])[-1], flush=True)
    p, _ = run([prep, "inspect", archive, "--json"], env=env)
    if p.returncode:
        sys.exit(p.stderr)
    info = json.loads(p.stdout)
    kinds = info["chunks_by_kind"]
    block_bytes = kinds["light_block"]["payload_bytes"] + kinds["geometry"]["payload_bytes"]
    view = info["views"][0]
    print(f"archive {archive}: {mib(info['archive_bytes'])}, block bytes {mib(block_bytes)} "
          f"({info['geometry']['triangles']} triangles, {info['lights']['vpls']} VPLs, {view['samples']} samples, "
          f"{view['submatrices']} submatrices, {view['mesh_blocks']} mesh blocks, {view['vertices']} vertices)",
          flush=True)

    runs = [("in-core", int(block_bytes * a.incore_factor))]
    runs += [(f"1/{f}", block_bytes // int(f)) for f in a.fractions.split(",")]
    results = []
    for name, budget in runs:
        out = os.path.join(a.work, f"{tag}_{name.replace('/', '_')}.exr")
        stats_path = out + ".json"
        cmd = [shade, "render", archive, "-o", out, "--stats", stats_path, "--device-budget", str(budget),
               "--strategy", a.strategy]
        print(f"render {name}: budget {mib(budget)} ...", end=" ", flush=True)
        p, wall = run(cmd, env=env)
        r = {"name": name, "budget": budget, "wall_s": wall, "rc": p.returncode}
        if p.returncode == 0:
            with open(stats_path) as f:
                r["stats"] = json.load(f)
            r["image"] = out
            print(f"{r['stats']['time_s']['total']:.1f} s", flush=True)
        else:
            m = re.search(r"below the [^(]*\((\d+) B\)", p.stderr)
            r["needs"] = int(m.group(1)) if m else None
            r["message"] = p.stderr.strip().splitlines()[-1] if p.stderr.strip() else ""
            print(f"exit {p.returncode}: {r['message']}", flush=True)
        results.append(r)

    base = results[0]
    if base["rc"] != 0:
        sys.exit("the in-core run failed: no ratios")
    bt = base["stats"]["time_s"]["total"]
    bu = base["stats"]["io"]["bytes_uploaded"]
    for r in results[1:]:
        if r["rc"] == 0:
            p, _ = run([shade, "compare", r["image"], base["image"], "--json"], env=env)
            r["compare"] = json.loads(p.stdout) if p.returncode == 0 else None

    head = ("| run | budget | time (s) | time / in-core | uploaded | uploaded / in-core | block loads | evictions "
            "| peak device | I/O hidden | max abs diff to in-core |")
    rows = [head, "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in results:
        if r["rc"] != 0:
            need = f"needs {mib(r['needs'])}" if r.get("needs") else r["message"]
            rows.append(f"| {r['name']} | {mib(r['budget'])} | exit {r['rc']}: {need} | | | | | | | | |")
            continue
        s = r["stats"]
        t, u = s["time_s"]["total"], s["io"]["bytes_uploaded"]
        diff = "—" if r is base else (f"{r['compare']['max_abs']:.3g}" if r.get("compare") else "?")
        rows.append(f"| {r['name']} | {mib(r['budget'])} | {t:.1f} | {t / bt:.3f} | {mib(u)} | {u / bu:.3f} | "
                    f"{s['io']['block_loads']} | {s['io']['evictions']} | {mib(s['device']['peak_bytes'])} | "
                    f"{s['time_s'].get('io_hidden_fraction', 0):.2f} | {diff} |")
    table = "\n".join(rows)
    setup = (f"Scene: {copies} bunnies in the Cornell box, {info['geometry']['triangles']:,} triangles, "
             f"{info['lights']['vpls']:,} VPLs, {a.resolution}x{a.resolution} ({view['samples']:,} samples), "
             f"--bounces {a.bounces}, prep --device-budget {a.prep_budget} {' '.join(prep_extra)}; archive {mib(info['archive_bytes'])}, "
             f"block bytes {mib(block_bytes)}; {view['submatrices']} submatrices, {view['mesh_blocks']} mesh blocks, "
             f"{view['vertices']} graph vertices; strategy {a.strategy}; device "
             f"{base['stats'].get('device_name', '?')}; host {platform.node()} ({os.cpu_count()} CPUs)"
             + (f"; prep {prep_s:.0f} s" if prep_s else ""))
    print()
    print(setup)
    print()
    print(table)
    eighth = next((r for r in results if r["name"] == "1/8"), None)
    if eighth and eighth["rc"] == 0:
        ratio = eighth["stats"]["time_s"]["total"] / bt
        print(f"\n1/8: {ratio:.3f}x the in-core time (goal <= 1.25x): {'met' if ratio <= 1.25 else 'MISSED'}")
    if a.markdown:
        with open(a.markdown, "w") as f:
            f.write(setup + "\n\n" + table + "\n")
    with open(os.path.join(a.work, tag + "_results.json"), "w") as f:
        json.dump({"setup": setup, "block_bytes": block_bytes, "runs": results}, f, indent=1)


if __name__ == "__main__":
    main()
