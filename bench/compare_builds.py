#!/usr/bin/env python3
"""The images and clamping stats of two builds' renders of the same archives, side by side.

Reads a bench/gi_bias_bench.py work folder (images NAME_<build>_VARIANT.exr with their stats
.json beside them) and prints, for each image of build B with one of build A, `ooc-shade compare`'s
max abs difference and relMSE of B against A, and both builds' clamping.compensated_luminance.

  python3 bench/compare_builds.py --work W --a base --b new [--shade build/ooc-shade]
"""
import argparse
import glob
import json
import os
import subprocess


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--work", required=True)
    ap.add_argument("--a", default="base")
    ap.add_argument("--b", default="new")
    ap.add_argument("--shade", default="build/ooc-shade")
    a = ap.parse_args()
    env = dict(os.environ, XDG_RUNTIME_DIR=os.environ.get("XDG_RUNTIME_DIR", "/tmp"))
    print("| image | max abs | relMSE | compensated luminance (a) | (b) | rel. diff |")
    print("|---|---:|---:|---:|---:|---:|")
    worst = 0.0
    for b_img in sorted(glob.glob(os.path.join(a.work, f"*_{a.b}_*.exr"))):
        a_img = b_img.replace(f"_{a.b}_", f"_{a.a}_")
        if not os.path.exists(a_img):
            continue
        m = json.loads(subprocess.run([a.shade, "compare", b_img, a_img, "--json"], env=env, check=True,
                                      stdout=subprocess.PIPE, text=True).stdout)
        ca = json.load(open(a_img[:-4] + ".json"))["clamping"].get("compensated_luminance", 0.0)
        cb = json.load(open(b_img[:-4] + ".json"))["clamping"].get("compensated_luminance", 0.0)
        rel = (cb - ca) / ca if ca else 0.0
        worst = max(worst, m["relmse"])
        name = os.path.basename(b_img).replace(f"_{a.b}_", "_")
        print(f"| {name} | {m['max_abs']:.3g} | {m['relmse']:.3g} | {ca:.9g} | {cb:.9g} | {rel:.2g} |")
    print(f"worst relMSE {worst:.3g}")


if __name__ == "__main__":
    main()
