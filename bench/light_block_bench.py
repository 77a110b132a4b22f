#!/usr/bin/env python3
"""Compact light blocks (format 1.5, issue 19) against the full layout, side by side.

For each scene it preps three archives in one invocation: with the baseline's binaries (main,
full light blocks), with this build (compact light blocks) and with this build and
`--full-light-blocks` (the unquantized blocks of the same partition); then per archive:

- the light blocks' bytes per VPL and per stored leaf, per field and per level of overlap
  (bench/light_block_bytes.py), and the archive's size;
- `ooc-shade plan` at the given fractions of the baseline archive's block bytes (light blocks +
  geometry chunks): the predicted bytes read;
- unless --plan-only, `ooc-shade render` of each archive (--repeats times, the three in turn):
  wall time and the kernels' time_s, and `ooc-shade compare` of the compact render against the
  full one of the same partition (what quantization moves) and of both against the baseline.

    python3 bench/light_block_bench.py --build build --base-build /work/base-bin/92f0af5
        [--scenes bunny-box,museum,bunny30] [--work DIR] [--repeats 3] [--fractions 16,64]
        [--plan-only] [--json FILE]

Scenes: bunny-box is the product's target case (the accuracy rule at 1 k VPLs, 256x256,
bench/accuracy_bench.py's camera and flags, render --error 1); museum is bench/museum_bench.py's
1-exhibit museum (1.1 M triangles, 100 k VPLs, 128x128, prepped at 1/64 of its estimated block
bytes); bunny30 is docs/bench-render.md's 30 bunnies (2.08 M triangles, 1 M VPLs, 128x128, prep
--device-budget 512MiB). The scene files are made where missing (make_bunny_box.py,
make_museum.py). Needs numpy.
"""
import argparse
import json
import os
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from prep_bench import run_measured, mib  # noqa: E402
import light_block_bytes  # noqa: E402

BOX_CAMERA = ["--eye", "0,0,3.9", "--target", "0,0,2.9", "--up", "0,1,0", "--fov", "39.3077", "--fov-axis", "smaller"]


def scene_setup(name, work):
    """(scene file, prep flags, render flags) of a scene, made where missing."""
    if name == "bunny-box":
        obj = os.path.join(work, "bunny-box", "scene.obj")
        if not os.path.exists(obj):
            subprocess.check_call([sys.executable, os.path.join(HERE, "make_bunny_box.py"),
                                   os.path.dirname(obj), "--copies", "1"])
        return obj, BOX_CAMERA + ["--resolution", "256x256", "--spp", "9", "--adaptive-spp", "--vpls", "1000",
                                  "--bounces", "1"], ["--error", "1"]
    if name == "bunny30":
        obj = os.path.join(work, "bunny30", "scene.obj")
        if not os.path.exists(obj):
            subprocess.check_call([sys.executable, os.path.join(HERE, "make_bunny_box.py"),
                                   os.path.dirname(obj), "--copies", "30"])
        return obj, BOX_CAMERA + ["--resolution", "128x128", "--vpls", "1000000", "--bounces", "1",
                                  "--device-budget", "512MiB"], []
    if name == "museum":
        d = os.path.join(work, "museum")
        xml = os.path.join(d, "museum.xml")
        if not os.path.exists(xml):
            subprocess.check_call([sys.executable, os.path.join(HERE, "make_museum.py"), d, "--triangles", "1e6",
                                   "--seed", "1", "--res", "128"])
        tri = json.load(open(os.path.join(d, "museum.json")))["exhibit_triangles"]
        budget = int((tri * 110 + 1e5 * 40) / 64)  # museum_bench.py's rule at --budget-fraction 64
        return xml, ["--vpls", "100000", "--resolution", "128x128", "--spp", "1", "--host-budget", "4GiB",
                     "--device-budget", str(budget), "--block-bytes", str(budget // 4), "--chunk-triangles",
                     str(max(1024, min(65536, budget // 880)))], []
    sys.exit(f"unknown scene {name}")


def block_bytes(shade_dir, archive):
    out = subprocess.run([os.path.join(shade_dir, "ooc-prep"), "inspect", archive, "--json"], capture_output=True,
                         text=True, check=True).stdout
    k = json.loads(out)["chunks_by_kind"]
    return sum(k[n]["payload_bytes"] for n in ("light_block", "geometry") if n in k)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--build", required=True)
    ap.add_argument("--base-build", required=True)
    ap.add_argument("--scenes", default="bunny-box,museum,bunny30")
    ap.add_argument("--work", default="/tmp/ooc-light-block-bench")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--fractions", default="16,64")
    ap.add_argument("--plan-only", action="store_true")
    ap.add_argument("--render-scenes", default="bunny-box,bunny30", help="scenes rendered unless --plan-only")
    ap.add_argument("--timeout", type=float, default=3600)
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    os.makedirs(a.work, exist_ok=True)
    sides = [("base", os.path.abspath(a.base_build), []), ("compact", os.path.abspath(a.build), []),
             ("full", os.path.abspath(a.build), ["--full-light-blocks"])]
    results = {}
    for scene in a.scenes.split(","):
        src, prep_flags, render_flags = scene_setup(scene, a.work)
        r = results[scene] = {"sides": {}}
        for label, build, extra in sides:
            archive = os.path.join(a.work, f"{scene}-{label}.ooc")
            cmd = [os.path.join(build, "ooc-prep"), "build", src, "-o", archive, *prep_flags, *extra, "--json"]
            rc, out, err, wall, cpu, peak, _ = run_measured(cmd, a.timeout)
            if rc != 0:
                sys.exit(f"{' '.join(cmd)} failed ({rc}):\n{err[-2000:]}")
            p = json.loads(out)
            m = light_block_bytes.measure(archive)
            r["sides"][label] = {"archive": archive, "prep_wall_s": wall, "prep_cpu_s": cpu,
                                 "archive_bytes": os.path.getsize(archive), "light_blocks": m,
                                 "light_block_bytes": p["blocks"]["light_block_bytes"],
                                 "partition": p.get("partition")}
            print(f"{scene} {label}: prep {wall:.1f} s wall {cpu:.1f} s CPU, archive "
                  f"{mib(os.path.getsize(archive))} MiB, light blocks {m['light_block_bytes'] / 2**20:.2f} MiB "
                  f"({m['bytes_per_vpl']:.1f} B/VPL, {m['bytes_per_stored_leaf']:.1f} B/leaf)", flush=True)
        base_blocks = block_bytes(sides[0][1], r["sides"]["base"]["archive"])
        r["base_block_bytes"] = base_blocks
        for f in [float(x) for x in a.fractions.split(",") if x]:
            budget = int(base_blocks / f)
            for label, build, _ in sides:
                cmd = [os.path.join(build, "ooc-shade"), "plan", r["sides"][label]["archive"], "--device-budget",
                       str(budget), "--strategies", "auto", "--json"]
                rc, out, err, wall, cpu, peak, _ = run_measured(cmd, a.timeout)
                s = r["sides"][label].setdefault("plan", {})
                if rc != 0:
                    s[f"1/{f:g}"] = {"failed": (err.strip().splitlines() or ["?"])[-1]}
                    print(f"{scene} {label} plan 1/{f:g}: FAILED {s[f'1/{f:g}']['failed']}", flush=True)
                    continue
                pl = json.loads(out)
                row = pl["strategies"][0]
                s[f"1/{f:g}"] = {"budget": budget, "chosen": row["chosen"], "search_s": row["search_s"],
                                 "predicted_bytes": row["predicted_bytes"]["min"], "unique_bytes": pl["unique_bytes"],
                                 "vertices": pl["graph"]["vertices"], "windows": pl["windows"]["count"]}
                print(f"{scene} {label} plan at 1/{f:g} ({mib(budget)} MiB): {row['chosen']} predicts "
                      f"{mib(row['predicted_bytes']['min'])} MiB read, compulsory {mib(pl['unique_bytes'])} MiB, "
                      f"{pl['windows']['count']} windows", flush=True)
        if a.plan_only or scene not in a.render_scenes.split(","):
            continue
        for k in range(a.repeats):
            for label, build, _ in sides:
                side = r["sides"][label]
                exr = os.path.join(a.work, f"{scene}-{label}.exr")
                stats = os.path.join(a.work, f"{scene}-{label}.stats.json")
                cmd = [os.path.join(build, "ooc-shade"), "render", side["archive"], "-o", exr, "--stats", stats,
                       *render_flags]
                rc, out, err, wall, cpu, peak, _ = run_measured(cmd, a.timeout)
                if rc != 0:
                    sys.exit(f"{' '.join(cmd)} failed ({rc}):\n{err[-2000:]}")
                st = json.load(open(stats))
                side.setdefault("renders", []).append({"wall_s": wall, "cpu_s": cpu, "time_s": st["time_s"]})
                print(f"{scene} {label} render {k}: {wall:.2f} s wall, kernels "
                      + ", ".join(f"{n} {v:.3f}" for n, v in (st["time_s"].get("kernels") or {}).items()), flush=True)
        cmp = {}
        for test, ref in (("compact", "full"), ("full", "base"), ("compact", "base")):
            out = subprocess.run([os.path.join(a.build, "ooc-shade"), "compare",
                                  os.path.join(a.work, f"{scene}-{test}.exr"), os.path.join(a.work, f"{scene}-{ref}.exr"),
                                  "--json"], capture_output=True, text=True).stdout
            cmp[f"{test} vs {ref}"] = json.loads(out) if out.strip() else None
            print(f"{scene} compare {test} vs {ref}: {out.strip()}", flush=True)
        r["compare"] = cmp
        for label in ("base", "compact", "full"):
            rs = r["sides"][label]["renders"]
            kern = {}
            for x in rs:
                for n, v in (x["time_s"].get("kernels") or {}).items():
                    kern.setdefault(n, []).append(v)
            print(f"{scene} {label}: render wall min {min(x['wall_s'] for x in rs):.2f} s, kernels min "
                  + ", ".join(f"{n} {min(v):.3f}" for n, v in kern.items()), flush=True)
    if a.json:
        with open(a.json, "w") as f:
            json.dump(results, f, indent=2)


if __name__ == "__main__":
    main()
