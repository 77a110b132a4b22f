#!/usr/bin/env python3
"""Shading-throughput benchmark: where the shading time goes, and how it compares.

In one invocation, for each scene:
  1. preps it once with BUILD_DIR/ooc-prep, and once more with --old-prep where given (an old
     ooc-shade that cannot read the new prep's format — 1.5's compact light blocks — renders
     the archive its own prep wrote; the relMSE then also holds the two preps' differences);
  2. renders it with the old ooc-shade (--old, a binary of an earlier commit) and the new one,
     alternating, --repeat times each, and reports the best end-to-end time of each and their
     ratio, the new binary's per-kernel device times (time_s.kernels), host time per vertex and
     work counts, and the relative MSE between the two images (`ooc-shade compare`);
  3. traces the shadow segments of the scene's exact render with the product's visibility
     kernel (over the binary BVH, its 4-wide collapse, that nearest child first, that with a
     triangle loop per leaf slot, that pushing without a branch per slot, and that traversed by
     the subgroup one and two rays at a time,
     taking turns) and with Embree on the same triangles (BUILD_DIR/shadow_ray_bench) and reports
     M rays/s of each, the ratio, and the per-lane traversal's SIMD utilization.
With --old-prep and --new-on-old, the new ooc-shade also renders the old prep's archive in each
turn (it still reads the older formats): the same input for both binaries, so that time ratio
and relMSE hold the shading alone and not the two preps' differences. Each row records the load
average (os.getloadavg) before and after the scene.
A second table lists every alternating run's per-kernel device times, wall time and CPU time
(user + system of all the render's threads) of both binaries (the machine is noisy: compare
pairs), a third the ray benchmark's kernel variants.

Scenes (--scenes, comma-separated):
  quickstart   the README's quick start: examples/cornell-box, 256x256, 20,000 VPLs
  bunny128     bench/make_bunny_box.py --copies 1 (69 k triangles + the box), 128x128, 100 k VPLs
  bunny512     the same at 512x512
  bunny30-128  30 bunnies (2.08 M triangles), 128x128, 1 M VPLs      (slow: minutes)
  bunny30-512  the same at 512x512                                   (slow: tens of minutes)
  target       the product's target case (bench/accuracy_bench.py's rule at 1k VPLs): the bunny
               box at 256x256, --spp 9 --adaptive-spp --vpls 1000 --bounces 1, rendered with
               --error 1
Default: quickstart,bunny128,bunny512.

Usage:
  bench/shade_speed_bench.py BUILD_DIR --old OLD_OOC_SHADE [--old-prep OLD_OOC_PREP] [--scenes LIST] [--repeat N]
                             [--new-on-old] [--work DIR] [--rays N] [--no-ray-bench] [--markdown FILE]
--no-ray-bench skips step 3 (the kernel and Embree on the same rays).
Needs Python 3 and the built programs (ooc-prep, ooc-shade, shadow_ray_bench).
"""
import argparse
import json
import os
import resource
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
CAMERA = ["--eye", "0,0,3.9", "--target", "0,0,2.9", "--up", "0,1,0", "--fov", "39.3077", "--fov-axis", "smaller"]
KERNELS = ["SAMPLELIGHTCUTS", "VISIBILITYTEST", "INTEGRATE", "RESOLVE"]


def scene_spec(name, work):
    """The scene's OBJ, its prep flags and its render flags."""
    cornell = os.path.join(ROOT, "examples", "cornell-box", "scene.obj")
    if name == "quickstart":
        return cornell, ["--resolution", "256x256", "--vpls", "20000"], []
    if name == "target":
        scene, _, _ = scene_spec("bunny128", work)
        return scene, ["--resolution", "256x256", "--spp", "9", "--adaptive-spp", "--vpls", "1000",
                       "--bounces", "1"], ["--error", "1"]
    copies, res, vpls = {"bunny128": (1, 128, 100000), "bunny512": (1, 512, 100000),
                         "bunny30-128": (30, 128, 1000000), "bunny30-512": (30, 512, 1000000)}[name]
    out = os.path.join(work, f"bunny{copies}")
    if not os.path.exists(os.path.join(out, "scene.obj")):
        subprocess.run([sys.executable, os.path.join(HERE, "make_bunny_box.py"), out, "--copies", str(copies)],
                       check=True, stdout=subprocess.DEVNULL)
    return os.path.join(out, "scene.obj"), ["--resolution", f"{res}x{res}", "--vpls", str(vpls)], []


def render(binary, archive, out, stats, flags):
    """Wall seconds, CPU seconds (user + system, all threads: less sensitive than the wall time
    to the steal time of a shared VM) and the stats record of one render."""
    t = time.monotonic()
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    subprocess.run([binary, "render", archive, "-o", out, "--stats", stats] + flags, check=True,
                   stderr=subprocess.DEVNULL)
    wall = time.monotonic() - t
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = r1.ru_utime + r1.ru_stime - r0.ru_utime - r0.ru_stime
    with open(stats) as f:
        return wall, cpu, json.load(f)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("build")
    ap.add_argument("--old", required=True, help="ooc-shade of the commit to compare against")
    ap.add_argument("--old-prep", help="ooc-prep of the same commit as --old: its archive is what --old renders")
    ap.add_argument("--new-on-old", action="store_true",
                    help="with --old-prep: also render the old prep's archive with the new ooc-shade")
    ap.add_argument("--scenes", default="quickstart,bunny128,bunny512")
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--rays", type=int, default=2000000, help="segments for the Embree comparison")
    ap.add_argument("--work", default="bench-work/shade-speed")
    ap.add_argument("--no-ray-bench", action="store_true", help="skip the kernel / Embree ray comparison")
    ap.add_argument("--markdown", help="also write the table as Markdown here")
    a = ap.parse_args()
    os.makedirs(a.work, exist_ok=True)
    os.environ.setdefault("XDG_RUNTIME_DIR", "/tmp")
    prep, shade = os.path.join(a.build, "ooc-prep"), os.path.join(a.build, "ooc-shade")
    rays_bench = os.path.join(a.build, "shadow_ray_bench")
    if a.new_on_old and not a.old_prep:
        ap.error("--new-on-old needs --old-prep")
    rows = []
    for name in a.scenes.split(","):
        load_before = os.getloadavg()
        scene, flags, render_flags = scene_spec(name, a.work)
        archive = os.path.join(a.work, name + ".ooc")
        subprocess.run([prep, "build", scene, "-o", archive] + CAMERA + flags, check=True,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        archives = {"old": archive, "new": archive}
        if a.old_prep:
            archives["old"] = os.path.join(a.work, name + ".old.ooc")
            subprocess.run([a.old_prep, "build", scene, "-o", archives["old"]] + CAMERA + flags, check=True,
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        turns = [("old", a.old), ("new", shade)]
        if a.new_on_old:
            archives["newold"] = archives["old"]
            turns.append(("newold", shade))
        best = {which: None for which, _ in turns}
        stats = {}
        runs = {which: [] for which, _ in turns}  # every run's wall s and kernel s, in turn
        for _ in range(a.repeat):
            for which, binary in turns:
                wall, cpu, s = render(binary, archives[which], os.path.join(a.work, f"{name}.{which}.exr"),
                                 os.path.join(a.work, f"{name}.{which}.json"), render_flags)
                runs[which].append(dict(s["time_s"].get("kernels") or {}, wall=wall, cpu=cpu))
                if best[which] is None or wall < best[which]:
                    best[which], stats[which] = wall, s
        cmp = subprocess.run([shade, "compare", os.path.join(a.work, f"{name}.new.exr"),
                              os.path.join(a.work, f"{name}.old.exr"), "--json"],
                             check=True, capture_output=True, text=True)
        relmse = json.loads(cmp.stdout).get("relmse")
        same_input = None
        if a.new_on_old:  # the new binary against the old one on the same (old) archive
            cmp2 = json.loads(subprocess.run([shade, "compare", os.path.join(a.work, f"{name}.newold.exr"),
                                              os.path.join(a.work, f"{name}.old.exr"), "--json"],
                                             check=True, capture_output=True, text=True).stdout)
            cpu_of = lambda w: min(x["cpu"] for x in runs[w])
            same_input = {"new_s": best["newold"], "speedup": best["old"] / best["newold"],
                          "cpu_speedup": cpu_of("old") / cpu_of("newold"),
                          "relmse_vs_old": cmp2.get("relmse"), "compare": cmp2,
                          "kernels_s": {n: (stats["newold"]["time_s"].get("kernels") or {}).get(n)
                                        for n in KERNELS},
                          "work": stats["newold"].get("work")}
        ray = {} if a.no_ray_bench else json.loads(
            subprocess.run([rays_bench, archive, "--rays", str(a.rays)], check=True, capture_output=True,
                           text=True).stdout)
        s = stats["new"]
        k = s["time_s"].get("kernels") or {}
        ko = stats["old"]["time_s"].get("kernels") or {}  # an old binary may predate the timestamps
        row = {"scene": name, "old_s": best["old"], "new_s": best["new"], "speedup": best["old"] / best["new"],
               "relmse_new_vs_old": relmse, "kernels_s": {n: k.get(n) for n in KERNELS},
               "old_kernels_s": {n: ko.get(n) for n in KERNELS} if ko else None,
               "old_compute_s": stats["old"]["time_s"]["compute"], "new_compute_s": s["time_s"]["compute"],
               "host_per_vertex_s": s["time_s"]["host_per_vertex"], "vertices": s["graph"]["scheduled_vertices"],
               "work": s["work"], "shadow_rays": s["rays"]["shadow"],
               "render_mrays_per_s": s["work"]["visibility_tests"] / k["VISIBILITYTEST"] * 1e-6
               if k.get("VISIBILITYTEST") else None,
               "runs": runs, "ray_bench": ray, "same_input": same_input,
               "load_avg_before": load_before, "load_avg_after": os.getloadavg()}
        rows.append(row)
        print(json.dumps(row), flush=True)
    fmt = lambda xs: ", ".join("-" if x is None else f"{x:.2f}" for x in xs)
    lines = ["| scene | old s | new s | speed-up | SAMPLELIGHTCUTS s | VISIBILITYTEST s | INTEGRATE s | RESOLVE s "
             "| kernel Mrays/s (bench) | Embree Mrays/s | ratio | relMSE new/old |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        k, b = r["kernels_s"], r["ray_bench"]
        lines.append(f"| {r['scene']} | {r['old_s']:.2f} | {r['new_s']:.2f} | {r['speedup']:.2f}x | "
                     + " | ".join(f"{k[n]:.2f}" if k[n] is not None else "-" for n in KERNELS)
                     + " | " + " | ".join(f"{b[n]:.3f}" if n in b else "-"
                                          for n in ("kernel_mrays_per_s", "embree_mrays_per_s", "ratio"))
                     + f" | {r['relmse_new_vs_old']:.2e} |")
    # Per kernel, each run of both binaries in turn (device seconds, time_s.kernels).
    lines += ["", "| scene | kernel | old s (runs) | new s (runs) | best old / best new |", "|---|---|---|---|---|"]
    for r in rows:
        # "new" renders the new prep's archive; "newold" (--new-on-old) the old prep's, as "old" does.
        for which, label in (("new", r["scene"]), ("newold", r["scene"] + " (new on the old archive)")):
            if which not in r["runs"]:
                continue
            for n in KERNELS + ["wall", "cpu"]:
                old = [x.get(n) for x in r["runs"]["old"]]
                new = [x.get(n) for x in r["runs"][which]]
                ratio = (f"{min(old) / min(new):.2f}x" if all(x is not None for x in old + new) and min(new) > 0
                         else "-")
                lines.append(f"| {label} | {n} | {fmt(old)} | {fmt(new)} | {ratio} |")
    # Each run of both binaries, and the ray benchmark's kernel variants (binary BVH, 4-wide).
    lines += ["", "| scene | old wall s (runs) | new wall s (runs) | old VISIBILITYTEST s | new VISIBILITYTEST s "
              "| bench BVH2 Mrays/s | bench BVH4 Mrays/s | bench BVH4 nearest-first Mrays/s "
              "| bench BVH4 loop per leaf slot Mrays/s | bench BVH4 branch-free push Mrays/s "
              "| bench subgroup 1 ray Mrays/s | bench subgroup 2 rays Mrays/s | node / leaf loop SIMD utilization |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        b = r["ray_bench"]
        lines.append(f"| {r['scene']} | {fmt(x['wall'] for x in r['runs']['old'])} | "
                     f"{fmt(x['wall'] for x in r['runs']['new'])} | "
                     f"{fmt(x.get('VISIBILITYTEST') for x in r['runs']['old'])} | "
                     f"{fmt(x.get('VISIBILITYTEST') for x in r['runs']['new'])} | "
                     + " | ".join(f"{b[k]:.2f}" if k in b else "-"
                                  for k in ("bvh2_mrays_per_s", "bvh4_mrays_per_s", "bvh4_near_mrays_per_s",
                                            "bvh4_slots_mrays_per_s", "bvh4_push_mrays_per_s",
                                            "bvh4_subgroup_mrays_per_s",
                                            "bvh4_subgroup2_mrays_per_s"))
                     + (" | {:.2f} / {:.2f} |".format(b["simd_bvh4"]["node_loop_utilization"],
                                                     b["simd_bvh4"]["leaf_loop_utilization"])
                        if "simd_bvh4" in b else " | - |"))
    # The new binary on the old prep's archive (--new-on-old): the same input for both.
    if any(r["same_input"] for r in rows):
        lines += ["", "| scene | old wall s | new-on-old-archive wall s | speed-up wall | speed-up CPU "
                  "| relMSE vs old (same archive) | load avg before / after |", "|---|---|---|---|---|---|---|"]
        for r in rows:
            si = r["same_input"]
            if si:
                lines.append(f"| {r['scene']} | {r['old_s']:.2f} | {si['new_s']:.2f} | {si['speedup']:.2f}x | "
                             f"{si['cpu_speedup']:.2f}x | {si['relmse_vs_old']:.2e} | "
                             f"{r['load_avg_before'][0]:.1f} / {r['load_avg_after'][0]:.1f} |")
    table = "\n".join(lines)
    print(table)
    if a.markdown:
        with open(a.markdown, "w") as f:
            f.write(table + "\n")


if __name__ == "__main__":
    main()
