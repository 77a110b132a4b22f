#!/usr/bin/env python3
"""SAMPLELIGHTCUTS benchmark: the lightcut kernel's cost per refinement, and what the cuts do.

Preps one archive (default: issue 17's target case, bunny-box at 256x256 with the accuracy rule's
1k-VPL settings) with BUILD/ooc-prep, then renders it with the old build's ooc-shade (--old, a
build directory or a binary) and this build's, alternating, --repeat times each at every --error,
and prints per binary the best SAMPLELIGHTCUTS device time (time_s.kernels), its ns per cut
refinement, the work (cuts, mean cut, refinements, capped cuts, shadow rays), the best wall time,
and the relative MSE of the new image against the old one (`ooc-shade compare`; 0 = the same
image). With --exact it also renders `--exact` once and reports both images' relMSE against it;
with --ref, against that reference EXR. The machine is shared: compare the two binaries' figures
of one invocation, not figures of different invocations.

Usage:
  bench/lightcut_bench.py BUILD --old OLD [--obj OBJ] [--archive A] [--errors 1,0.1] [--repeat N]
                          [--work DIR] [--exact] [--ref REF.exr]
"""
import argparse
import json
import os
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
CAMERA = ["--eye", "0,0,3.9", "--target", "0,0,2.9", "--up", "0,1,0", "--fov", "39.3077",
          "--fov-axis", "smaller", "--resolution", "256x256"]
RULE = ["--vpls", "1000", "--bounces", "1", "--spp", "9", "--adaptive-spp"]


def shade_binary(path):
    return os.path.join(path, "ooc-shade") if os.path.isdir(path) else path


def render(binary, archive, out, stats, extra):
    env = dict(os.environ, XDG_RUNTIME_DIR=os.environ.get("XDG_RUNTIME_DIR", "/tmp"))
    t = time.monotonic()
    subprocess.run([binary, "render", archive, "-o", out, "--stats", stats, *extra], check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    wall = time.monotonic() - t
    with open(stats) as f:
        return wall, json.load(f)


def compare(binary, test, ref):
    r = subprocess.run([binary, "compare", test, ref, "--json"], check=True, capture_output=True, text=True)
    return json.loads(r.stdout)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("build")
    ap.add_argument("--old", required=True, help="ooc-shade (or its build directory) to compare against")
    ap.add_argument("--obj", default="/work/tmp/acc/w/bunny-box/scene.obj",
                    help="scene to prep (default: bunny-box; make it with bench/make_bunny_box.py --copies 1)")
    ap.add_argument("--archive", help="use this archive instead of prepping --obj")
    ap.add_argument("--errors", default="1")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--work", default="bench-work/lightcut")
    ap.add_argument("--exact", action="store_true", help="also render --exact and measure both against it")
    ap.add_argument("--ref", help="a reference EXR to measure both images against")
    a = ap.parse_args()
    os.makedirs(a.work, exist_ok=True)
    new, old = shade_binary(os.path.join(a.build, "ooc-shade")), shade_binary(a.old)
    archive = a.archive
    if not archive:
        archive = os.path.join(a.work, "scene.ooc")
        subprocess.run([os.path.join(a.build, "ooc-prep"), "build", a.obj, "-o", archive, *CAMERA, *RULE],
                       check=True, stdout=subprocess.DEVNULL)
    exact = None
    if a.exact:
        exact = os.path.join(a.work, "exact.exr")
        render(new, archive, exact, os.path.join(a.work, "exact.json"), ["--exact"])
    print(f"archive {archive}; old {old}; new {new}")
    print("| --error | binary | SAMPLELIGHTCUTS s | ns / refinement | cuts | mean cut | refinements | capped "
          "| shadow rays | wall s | relMSE vs old | vs --exact | vs ref |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for e in a.errors.split(","):
        best = {}
        for _ in range(a.repeat):
            for name, b in (("old", old), ("new", new)):
                out = os.path.join(a.work, f"{name}_e{e}.exr")
                wall, s = render(b, archive, out, os.path.join(a.work, f"{name}_e{e}.json"), ["--error", e])
                k = s["time_s"]["kernels"]["SAMPLELIGHTCUTS"]
                w0, k0, _ = best.get(name, (1e30, 1e30, None))
                best[name] = (min(w0, wall), min(k0, k), s)
        for name, b in (("old", old), ("new", new)):
            wall, k, s = best[name]
            out = os.path.join(a.work, f"{name}_e{e}.exr")
            lc, work = s["lightcuts"], s["work"]
            ref_old = compare(new, out, os.path.join(a.work, f"old_e{e}.exr"))["relmse"]
            vs_exact = f"{compare(new, out, exact)['relmse']:.3g}" if exact else ""
            vs_ref = f"{compare(new, out, a.ref)['relmse']:.4g}" if a.ref else ""
            print(f"| {e} | {name} | {k:.3f} | {1e9 * k / max(1, work['cut_refinements']):.0f} | {lc['cuts']} "
                  f"| {lc['mean_cut_size']:.2f} | {work['cut_refinements']} | {lc['capped_cuts']} "
                  f"| {s['rays']['shadow']} | {wall:.2f} | {ref_old:.3g} | {vs_exact} | {vs_ref} |")
        sys.stdout.flush()


if __name__ == "__main__":
    main()
