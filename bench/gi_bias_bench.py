#!/usr/bin/env python3
"""Which part of the full-GI bias is which: the geometry-term bound, the cut cap, VPL noise.

For each scene, VPL count and prep seed, preps one archive (with the first build's ooc-prep, so
every build renders the same VPLs and samples) and renders it with each build and each render
variant, in turn, in one invocation; each image is compared with the scene's reference
(`ooc-shade compare --json`) and the render's stats are kept. Prints, per scene, VPL count,
build and variant: the mean over the seeds of relMSE and mean bias, each seed's bias, and the
stats' clamping.removed_fraction, clamping.compensated_fraction (where the build reports it)
and lightcuts.capped_fraction. A JSON line per render goes to --out.

Variants (--variants, comma-separated NAME or NAME=EXTRA_ARGS with ';' between args):
  rule          --error min(RULE_MAX_ERROR, RULE_SCALE / N), the rule of docs/accuracy.md (0.5 and 600
                since the stratified cluster estimate, 0.3 and 500 before it, with prep
                --initial-light-depth 0: pass --prep-extra; 1 and 1000 before 2026-12-25)
  exact         --exact (the same VPLs, no cut: separates the cut's error)
  md=F          the rule with --min-distance F (a number, or xK: K times the default fraction)
  any=ARGS      the rule plus ARGS ("--foo;1")

  python3 bench/gi_bias_bench.py --builds base=/work/base-bin/4635a9b,new=build \\
      --scenes cornell-box-gi,cornell-box-measured-gi --vpls 3000,10000,30000 --seeds 3 \\
      --variants rule,exact --refs /work/tmp/acc128 --work W --out W/gi.jsonl
"""
import argparse
import json
import os
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
SHARED = os.path.normpath(os.path.join(HERE, "..", "..", "shared", "scenes"))
if not os.path.isdir(SHARED):
    SHARED = "/work/shared/scenes"

CAM_CB = dict(eye="0,0,3.9", target="0,0,2.9", up="0,1,0", fov="39.3077", axis="smaller")
CAM_CBM = dict(eye="278,273,-800", target="278,273,-799", up="0,1,0", fov="39.3077", axis="y")
SCENES = {
    "cornell-box-gi": ("cornell-box", CAM_CB, 24),
    "cornell-box-measured-gi": ("cornell-box-measured", CAM_CBM, 24),
    "cornell-box": ("cornell-box", CAM_CB, 1),
    "cornell-box-measured": ("cornell-box-measured", CAM_CBM, 0),
}


def default_fraction(n):
    return min(0.04, 0.01 * (30000.0 / n) ** 0.25)


def run(cmd):
    env = dict(os.environ, XDG_RUNTIME_DIR=os.environ.get("XDG_RUNTIME_DIR", "/tmp"), OOC_LOG_LEVEL="warn")
    t0 = time.perf_counter()
    p = subprocess.run(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    dt = time.perf_counter() - t0
    if p.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({p.returncode}):\n{p.stderr[-2000:]}")
    return p.stdout, dt


def variant_args(v, n, a):
    name, _, extra = v.partition("=")
    error = min(a.rule_max_error, a.rule_scale / n)
    if name == "exact":
        return ["--exact"]
    args = ["--error", f"{error:.4g}"]
    if name == "md":
        f = default_fraction(n) * float(extra[1:]) if extra.startswith("x") else float(extra)
        args += ["--min-distance", f"{f:.6g}"]
    elif name != "rule" and extra:
        args += extra.split(";")
    return args


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--builds", required=True, help="NAME=DIR,... (ooc-prep and ooc-shade in DIR; the first preps)")
    ap.add_argument("--scenes", default="cornell-box-gi,cornell-box-measured-gi")
    ap.add_argument("--vpls", default="3000,10000,30000")
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--variants", default="rule,exact")
    ap.add_argument("--rule-scale", type=float, default=600)
    ap.add_argument("--rule-max-error", type=float, default=0.5)
    ap.add_argument("--exact-max", type=int, default=10000, help="skip exact above this VPL count")
    ap.add_argument("--refs", default="/work/tmp/acc128", help="folder with SCENE_ref.exr at --res")
    ap.add_argument("--res", type=int, default=128)
    ap.add_argument("--spp", type=int, default=9)
    ap.add_argument("--prep-extra", default="", help="more ooc-prep build args, ';' between them (e.g. --max-cut;256)")
    ap.add_argument("--tag", default="", help="added to the archives' names (with --prep-extra)")
    ap.add_argument("--work", required=True)
    ap.add_argument("--out", required=True, help="JSON lines, one per render")
    a = ap.parse_args()
    os.makedirs(a.work, exist_ok=True)
    builds = [tuple(b.split("=", 1)) for b in a.builds.split(",")]
    rows = []
    with open(a.out, "a") as out:
        for scene in a.scenes.split(","):
            folder, cam, bounces = SCENES[scene]
            obj = os.path.join(SHARED, folder, "scene.obj")
            ref = os.path.join(a.refs, f"{scene}_ref.exr")
            for n in [int(x) for x in a.vpls.split(",")]:
                for seed in range(1, a.seeds + 1):
                    arch = os.path.join(a.work, f"{scene}_{n}_s{seed}{a.tag}.ooc")
                    if not os.path.exists(arch):
                        run([os.path.join(builds[0][1], "ooc-prep"), "build", obj, "-o", arch, "--eye", cam["eye"],
                             "--target", cam["target"], "--up", cam["up"], "--fov", cam["fov"], "--fov-axis",
                             cam["axis"], "--resolution", f"{a.res}x{a.res}", "--vpls", str(n), "--bounces",
                             str(bounces), "--spp", str(a.spp), "--adaptive-spp", "--seed", str(seed),
                             *[x for x in a.prep_extra.split(";") if x]])
                    for v in a.variants.split(","):
                        if v == "exact" and n > a.exact_max:
                            continue
                        for bname, bdir in builds:
                            img = os.path.join(a.work, f"{scene}_{n}_s{seed}{a.tag}_{bname}_{v.replace('=', '')}.exr")
                            stats = img[:-4] + ".json"
                            _, secs = run([os.path.join(bdir, "ooc-shade"), "render", arch, "-o", img, "--stats",
                                           stats, *variant_args(v, n, a)])
                            m = json.loads(run([os.path.join(bdir, "ooc-shade"), "compare", img, ref, "--json"])[0])
                            st = json.load(open(stats))
                            cl, lc = st.get("clamping", {}), st.get("lightcuts", {})
                            row = dict(scene=scene, vpls=n, seed=seed, build=bname + a.tag, variant=v, shade_s=secs,
                                       relmse=m["relmse"], bias=m["mean_rel_bias"],
                                       removed=cl.get("removed_fraction"),
                                       compensated=cl.get("compensated_fraction"),
                                       capped=lc.get("capped_fraction"), mean_cut=lc.get("mean_cut_size"))
                            rows.append(row)
                            out.write(json.dumps(row) + "\n")
                            out.flush()
                            print(f"{scene} {n} s{seed} {bname} {v}: relMSE {row['relmse']:.3e} bias "
                                  f"{100 * row['bias']:+.2f}% removed {row['removed']} capped {row['capped']} "
                                  f"{secs:.1f}s", file=sys.stderr, flush=True)
    summarize(rows)


def summarize(rows):
    keys = []
    for r in rows:
        k = (r["scene"], r["vpls"], r["build"], r["variant"])
        if k not in keys:
            keys.append(k)
    print("| scene | VPLs | build | variant | relMSE (mean) | bias (mean) | bias per seed | removed | compensated | capped |")
    print("|---|---:|---|---|---:|---:|---|---:|---:|---:|")
    for k in keys:
        rs = [r for r in rows if (r["scene"], r["vpls"], r["build"], r["variant"]) == k]
        mean = lambda f: sum(f(r) for r in rs) / len(rs)
        per_seed = ", ".join(f"{100 * r['bias']:+.2f}" for r in rs)
        opt = lambda key: (f"{100 * mean(lambda r: r[key]):.2f} %" if all(r[key] is not None for r in rs) else "")
        print(f"| {k[0]} | {k[1]} | {k[2]} | {k[3]} | {mean(lambda r: r['relmse']):.2e} | "
              f"{100 * mean(lambda r: r['bias']):+.2f} % | "
              f"{per_seed} | {opt('removed')} | {opt('compensated')} | "
              f"{opt('capped')} |")


if __name__ == "__main__":
    main()
