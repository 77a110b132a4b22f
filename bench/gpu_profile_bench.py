#!/usr/bin/env python3
"""`ooc-shade plan --gpu-profile` (issue 19 part 4): the model checked on this machine, then
its predictions for other devices.

1. Renders ARCHIVE in core with --stats (the calibration: each kernel's seconds per planned
   invocation on this machine).
2. The check: renders ARCHIVE at device budgets of 1/F of its block bytes (above the least
   budget) and compares each measured render time with `plan --gpu-profile` for this machine
   (memory = that budget, speedup 1, the calibration's kernel costs, --upload-gbps as the bus,
   the in-core render's set-up and per-vertex host time), in the same run.
3. The prediction: `plan --gpu-profile PROFILE --kernel-stats` for each of --profiles (gtx680,
   h100 by default), and, with --plan-archive, for a larger archive calibrated by this one
   (per-invocation costs passed as lightcuts_us / visibility_us / integrate_us: the museum at
   full size, planned from a small museum's render).

    python3 bench/gpu_profile_bench.py --build build --archive A.ooc [--fractions 4,16]
        [--profiles gtx680,h100] [--plan-archive BIG.ooc] [--render-args "--error 0.1"]
        [--work DIR --reuse-calibration]

`--fractions ""` skips the check (step 2).

Prints a markdown table per step.
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time


def run(cmd):
    t0 = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        sys.exit(f"{' '.join(cmd)}: exit {p.returncode}\n{p.stderr[-2000:]}")
    return p.stdout, time.perf_counter() - t0


def plan(shade, archive, profile, extra, budget=None, strategy=None):
    cmd = [shade, "plan", archive, "--strategies", strategy or "auto", "--json", "--gpu-profile", profile, *extra]
    if strategy:
        cmd += ["--strategy", strategy]  # the path the profile's timeline follows
    if budget:
        cmd += ["--device-budget", str(budget)]
    out, _ = run(cmd)
    return json.loads(out)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--build", required=True)
    ap.add_argument("--archive", required=True)
    ap.add_argument("--fractions", default="4,16", help="device budgets of the check: block bytes / F")
    ap.add_argument("--budgets", default="", help="device budgets of the check in bytes (instead of --fractions)")
    ap.add_argument("--profiles", default="gtx680,h100")
    ap.add_argument("--plan-archive", help="a larger archive to predict with this archive's calibration")
    ap.add_argument("--upload-gbps", type=float, default=5.0,
                    help="this machine's 'bus' for the check (lavapipe uploads are memcpy)")
    ap.add_argument("--render-args", default="", help="extra ooc-shade render flags, e.g. --error 0.1 (plan "
                    "counts invocations by the cut capacity; the calibration carries the rest)")
    ap.add_argument("--plan-strategy", default=None,
                    help="the travel path --plan-archive is predicted on (default auto; at the museum's full size "
                         "auto's search takes longer than a quarter of an hour, naive1 does not search)")
    ap.add_argument("--work")
    ap.add_argument("--reuse-calibration", action="store_true",
                    help="use the calibration render a run with the same --work made before (in_core.stats.json and "
                         "its wall time, in_core.wall) instead of rendering again")
    a = ap.parse_args()
    shade = os.path.join(a.build, "ooc-shade")
    work = a.work or tempfile.mkdtemp(prefix="ooc_gpu_profile_")
    os.makedirs(work, exist_ok=True)
    extra = a.render_args.split()

    # 1. The calibration.
    cal = os.path.join(work, "in_core.stats.json")
    if a.reuse_calibration and os.path.exists(cal) and os.path.exists(cal[:-len(".stats.json")] + ".wall"):
        wall = float(open(cal[:-len(".stats.json")] + ".wall").read())
    else:
        _, wall = run([shade, "render", a.archive, "-o", os.path.join(work, "in_core.exr"), "--stats", cal, *extra])
        with open(cal[:-len(".stats.json")] + ".wall", "w") as f:
            f.write(f"{wall:.3f}\n")
    s = json.load(open(cal))
    vertices = max(1, s["graph"]["scheduled_vertices"])
    kernels = sum(s["time_s"]["kernels"].get(k, 0) for k in ("SAMPLELIGHTCUTS", "VISIBILITYTEST", "INTEGRATE"))
    host_vertex_us = 1e6 * max(0.0, s["time_s"]["compute"] - kernels) / vertices
    fixed_s = max(0.0, wall - s["time_s"]["compute"])
    blocks = s["io"]["unique_bytes"]
    least = s["device"]["min_budget_bytes"]
    reserve = s["device"]["reserve_bytes"]
    print(f"calibration: in-core render {wall:.2f} s wall, kernels {kernels:.2f} s, {vertices} vertices, "
          f"host {host_vertex_us:.0f} us/vertex, fixed {fixed_s:.2f} s; blocks {blocks / 2**20:.1f} MiB, "
          f"least budget {least / 2**20:.1f} MiB")

    # 2. The check on this machine.
    here = f"speedup=1,pcie={a.upload_gbps},vertex_us={host_vertex_us:.1f},fixed_s={fixed_s:.3f}"
    print("\n| device budget | measured s | predicted s | ratio | loaded MiB (render's scheduled / model) | windows |")
    print("|---|---:|---:|---:|---|---:|")
    checks = ([(int(b), "given") for b in a.budgets.split(",") if b] or
              [(max(int(reserve + blocks / f), int(least * 1.05)), f"blocks / {f:g}")
               for f in [float(x) for x in a.fractions.split(",") if x]])
    for budget, why in checks:
        stats = os.path.join(work, f"b{budget}.stats.json")
        _, t = run([shade, "render", a.archive, "-o", os.path.join(work, f"b{budget}.exr"), "--stats", stats,
                    "--device-budget", str(budget), *extra])
        r = json.load(open(stats))
        p = plan(shade, a.archive, here, ["--kernel-stats", cal], budget)["gpu_profile"]
        print(f"| {budget / 2**20:.1f} MiB ({why}) | {t:.2f} | {p['predicted_s']:.2f} | "
              f"{p['predicted_s'] / t:.2f} | {r['io']['scheduled_bytes'] / 2**20:.1f} / "
              f"{p['uploaded_bytes'] / 2**20:.1f} | {r['device']['windows']} |")

    # 3. Other devices.
    print("\n| archive | profile | predicted s | kernels s | uploads s | waiting s | uploaded | bound |")
    print("|---|---|---:|---:|---:|---:|---:|---|")
    per_inv = None
    for archive in [a.archive] + ([a.plan_archive] if a.plan_archive else []):
        for prof in a.profiles.split(","):
            if archive == a.archive:
                r = plan(shade, archive, prof, ["--kernel-stats", cal])
                per_inv = r["gpu_profile"]["profile"]["here_s_per_invocation"]
            else:
                keys = (f",lightcuts_us={1e6 * per_inv['SAMPLELIGHTCUTS']:.6g}"
                        f",visibility_us={1e6 * per_inv['VISIBILITYTEST']:.6g}"
                        f",integrate_us={1e6 * per_inv['INTEGRATE']:.6g}")
                r = plan(shade, archive, prof + keys, [], strategy=a.plan_strategy)
            p = r["gpu_profile"]
            print(f"| {os.path.basename(archive)} | {prof} | {p['predicted_s']:.2f} | {p['kernel_s']:.2f} | "
                  f"{p['upload_s']:.2f} | {p['stall_s']:.2f} | {p['uploaded_bytes'] / 2**30:.2f} GiB | {p['bound']} |")


if __name__ == "__main__":
    main()
