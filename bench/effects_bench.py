#!/usr/bin/env python3
"""Simulating only the effects a scene calls for: a diffuse scene rendered with the specialised
(diffuse-only) kernels and with the full (glossy) kernels forced by --effects glossy=on, side by
side in one run.

usage: bench/effects_bench.py BUILD_DIR [--resolution 128x128] [--vpls 20000] [--repeat 3]
Prints the median shade times and their ratio (full / specialised)."""
import argparse, json, os, statistics, subprocess, sys, tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CAMERA = ["--eye", "0,0,3.9", "--target", "0,0,2.9", "--up", "0,1,0", "--fov", "39.3077", "--fov-axis", "smaller"]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("build")
    ap.add_argument("--resolution", default="128x128")
    ap.add_argument("--vpls", default="20000")
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    env = dict(os.environ, XDG_RUNTIME_DIR=os.environ.get("XDG_RUNTIME_DIR", "/tmp"))
    with tempfile.TemporaryDirectory() as d:
        archive = os.path.join(d, "cb.ooc")
        subprocess.run([os.path.join(a.build, "ooc-prep"), "build", os.path.join(ROOT, "examples/cornell-box/scene.obj"),
                        "-o", archive, "--resolution", a.resolution, "--vpls", a.vpls] + CAMERA,
                       check=True, env=env, stderr=subprocess.DEVNULL)
        times = {"specialised": [], "full": []}
        for _ in range(a.repeat):  # interleaved, so machine noise hits both alike
            for name, eff in (("specialised", ""), ("full", "glossy=on")):
                stats = os.path.join(d, name + ".json")
                subprocess.run([os.path.join(a.build, "ooc-shade"), "render", archive, "-o", os.path.join(d, name + ".exr"),
                                "--stats", stats, "--effects", eff], check=True, env=env, stderr=subprocess.DEVNULL)
                s = json.load(open(stats))
                times[name].append(s["time_s"]["compute"])
                assert s["kernels"]["variant"] == ("diffuse" if name == "specialised" else "glossy")
        spec, full = statistics.median(times["specialised"]), statistics.median(times["full"])
        print(f"diffuse Cornell box {a.resolution}, {a.vpls} VPLs, median of {a.repeat}")
        print(f"  specialised (diffuse kernels): {spec:.3f} s compute")
        print(f"  full (glossy kernels forced):  {full:.3f} s compute")
        print(f"  ratio full / specialised:      {full / spec:.2f}x")


if __name__ == "__main__":
    sys.exit(main())
