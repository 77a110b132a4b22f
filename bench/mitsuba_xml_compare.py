#!/usr/bin/env python3
"""One Mitsuba 3 XML scene rendered by Mitsuba and by ooc from the same file, compared.

Mitsuba path-traces SCENE.xml (its own integrator and film, with the same -D parameters and
res=--res; --spp samples per pixel as passes of 256 with different seeds, averaged); ooc runs `ooc-prep build SCENE.xml` (the film's size and max_depth become the
view and --bounces) and `ooc-shade render`; `ooc-shade compare` gives the metrics of
../shared/scenes/README.md. Prints one JSON line per scene with relmse, mean_rel_bias, lum_mape
and the times. docs/mitsuba.md's glossy measurement is

    bench/mitsuba_xml_compare.py --build build --res 64 --spp 1024 --vpls 20000 --ooc-spp 4 \
        -D small_box=gold -D large_box=blue-plastic tests/data/cornell-box/scene.xml

Usage: mitsuba_xml_compare.py --build BUILD_DIR [--res N] [--spp N] [--vpls N] [--ooc-spp N]
       [-D NAME=VALUE ...] SCENE.xml [SCENE.xml ...]
Needs: pip install mitsuba numpy (the scalar_rgb variant: no LLVM needed).
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("scenes", nargs="+")
    ap.add_argument("--build", required=True, help="the build folder (ooc-prep, ooc-shade)")
    ap.add_argument("--res", type=int, default=64, help="the scene's $res parameter (the film's size in ours)")
    ap.add_argument("--spp", type=int, default=1024, help="Mitsuba's samples per pixel")
    ap.add_argument("--vpls", type=int, default=20000)
    ap.add_argument("--ooc-spp", type=int, default=4, help="ooc-prep --spp")
    ap.add_argument("-D", "--define", action="append", default=[], help="NAME=VALUE, for both renderers")
    args = ap.parse_args()

    import mitsuba as mi
    import numpy as np
    mi.set_variant("scalar_rgb")
    prep = os.path.join(args.build, "ooc-prep")
    shade = os.path.join(args.build, "ooc-shade")
    params = dict(d.split("=", 1) for d in args.define)
    with tempfile.TemporaryDirectory() as tmp:
        for scene in args.scenes:
            name = os.path.splitext(os.path.basename(scene))[0]
            t0 = time.time()
            # The scene's $res (if it has one) is --res for both renderers.
            loaded = mi.load_file(scene, res=str(args.res), **params)
            passes = max(1, args.spp // 256)
            img = np.mean([np.array(mi.render(loaded, spp=min(256, args.spp), seed=k)) for k in range(passes)], axis=0)
            ref = os.path.join(tmp, name + "_ref.exr")
            mi.Bitmap(img[:, :, :3]).write(ref)
            mitsuba_s = time.time() - t0

            archive, image = os.path.join(tmp, name + ".ooc"), os.path.join(tmp, name + ".exr")
            defines = sum((["-D", d] for d in args.define + ["res=%d" % args.res]), [])
            t0 = time.time()
            subprocess.run([prep, "build", *defines, scene, "-o", archive, "--vpls", str(args.vpls),
                            "--spp", str(args.ooc_spp)], check=True, stderr=subprocess.DEVNULL)
            subprocess.run([shade, "render", archive, "-o", image], check=True, stderr=subprocess.DEVNULL)
            ooc_s = time.time() - t0
            m = json.loads(subprocess.run([shade, "compare", image, ref, "--json"], check=True,
                                          capture_output=True, text=True).stdout)
            print(json.dumps({"scene": scene, "relmse": m["relmse"], "mean_rel_bias": m["mean_rel_bias"],
                              "lum_mape": m["lum_mape"], "mitsuba_spp": passes * min(256, args.spp),
                              "mitsuba_s": round(mitsuba_s, 2), "ooc_s": round(ooc_s, 2)}))
            sys.stdout.flush()


if __name__ == "__main__":
    main()
