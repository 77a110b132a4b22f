#!/usr/bin/env python3
"""What accuracy costs in time: error against time over --error, --vpls, --spp and --exact.

For each scene: sweeps the lightcut threshold --error, the VPL count --vpls and --exact, timing
ooc-prep (prep_s) and ooc-shade render (shade_s), and measures each image against
  (a) the --exact image with the same VPLs (the lightcut error), and
  (b) the path-traced reference (the total error: VPL noise, clamping bias, lightcut error),
with the metrics of ../shared/scenes/README.md (`ooc-shade compare TEST REF --json`). Mitsuba
3's path tracer renders the same scene on the same machine in the same run (an spp sweep) as
the peer's curve. ooc's own curve ("rule") follows one rule a user can apply to any scene: prep
with --spp RULE_SPP --adaptive-spp --initial-light-depth RULE_LIGHT_DEPTH, raise --vpls N for a
lower error, and render with --error min(RULE_MAX_ERROR, RULE_SCALE / N) (more VPLs, finer
cuts; since 2026-12-25 depth 0, 0.3 and 500, before that depth 2, 1 and 1000). For each of Mitsuba's errors at 16, 64
and 256 spp it prints the least time the rule needs to reach it (prep + shade, and shade alone)
and the ratio to Mitsuba's time. Writes OUT/accuracy.csv and OUT/accuracy.png (error against
time, log-log, one curve per knob and scene).

Scenes: ../shared/scenes/cornell-box (max_depth 3 reference, --bounces 1),
../shared/scenes/cornell-box-measured (max_depth 2 reference, --bounces 0) and bunny-box, the
Stanford bunny (../shared/scenes/bunny-raw) in the example Cornell box written by
bench/make_bunny_box.py --copies 1, whose reference this script path-traces with Mitsuba
(max_depth 3, --ref-spp spp); cornell-box-gi and cornell-box-measured-gi are the two boxes with
full global illumination (--bounces 24 against the max_depth -1 references). Renders are
RES x RES (default 128); the shipped 256x256 references are reduced by 2x2 box averaging (exact
for a box pixel filter).

Usage: accuracy_bench.py --build BUILD_DIR [--out docs] [--res 128] [--scenes a,b,c] [--quick]
       [--baseline OLD_BUILD_DIR --repeat K]   (the older build's rule beside this one's, interleaved;
                                                its rule is --baseline-rule's, the old one by default)
       [--seeds K]   (each rule point over prep seeds 1..K: mean error, bias and time)
Needs: pip install mitsuba matplotlib numpy; for llvm_ad_rgb (default; --variant scalar_rgb
otherwise) LLVM >= 16: apt-get install libllvm19, DRJIT_LIBLLVM_PATH is set below if unset.
"""
import argparse
import csv
import json
import os
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
SOURCE = os.path.dirname(HERE)
SHARED = os.path.join(SOURCE, "..", "shared", "scenes")
LLVM = "/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1"


def log(*a):
    print(*a, file=sys.stderr, flush=True)


# ------------------------------------------------------------------------------------------
# Scenes

def scene_table(work, res):
    cb = os.path.join(SHARED, "cornell-box")
    cbm = os.path.join(SHARED, "cornell-box-measured")
    bunny_dir = os.path.join(work, "bunny-box")
    if not os.path.exists(os.path.join(bunny_dir, "scene.obj")):
        subprocess.run([sys.executable, os.path.join(HERE, "make_bunny_box.py"), bunny_dir, "--copies", "1",
                        "--bunny", os.path.join(SHARED, "bunny-raw", "bunny.ply")], check=True,
                       stdout=subprocess.DEVNULL)
    cam_cb = dict(origin=[0, 0, 3.9], target=[0, 0, 2.9], up=[0, 1, 0], fov=39.3077, axis="smaller")
    cam_cbm = dict(origin=[278, 273, -800], target=[278, 273, -799], up=[0, 1, 0], fov=39.3077, axis="y")
    return {
        "cornell-box": dict(obj=os.path.join(cb, "scene.obj"), cam=cam_cb, bounces=1,
                            ref=os.path.join(cb, "ref_md3.exr")),
        "cornell-box-measured": dict(obj=os.path.join(cbm, "scene.obj"), cam=cam_cbm, bounces=0,
                                     ref=os.path.join(cbm, "ref_md2.exr")),
        "bunny-box": dict(obj=os.path.join(bunny_dir, "scene.obj"), cam=cam_cb, bounces=1, ref=None),
        # Full global illumination against the unbounded-depth references: --bounces high enough
        # that the light the truncation drops is far below the bias goal (the measured box's
        # walls have albedo 1: 8 bounces still drop about 6 %).
        "cornell-box-gi": dict(obj=os.path.join(cb, "scene.obj"), cam=cam_cb, bounces=24, max_depth=-1,
                               ref=os.path.join(cb, "ref_mdinf.exr")),
        "cornell-box-measured-gi": dict(obj=os.path.join(cbm, "scene.obj"), cam=cam_cbm, bounces=24, max_depth=-1,
                                        ref=os.path.join(cbm, "ref_mdinf.exr")),
    }


# ------------------------------------------------------------------------------------------
# Mitsuba 3: the OBJ + MTL as the scenes README says (twosided diffuse Kd, one-sided area
# emitters Ke, face normals, box filter, path integrator).

def load_obj(path):
    verts, groups, mtllib, cur = [], {}, None, "default"
    for line in open(path):
        w = line.split()
        if not w:
            continue
        if w[0] == "v":
            verts.append(tuple(float(x) for x in w[1:4]))
        elif w[0] == "f":
            idx = []
            for t in w[1:]:
                i = int(t.split("/")[0])
                idx.append(i - 1 if i > 0 else len(verts) + i)
            for k in range(1, len(idx) - 1):
                groups.setdefault(cur, []).append((idx[0], idx[k], idx[k + 1]))
        elif w[0] == "usemtl":
            cur = w[1]
        elif w[0] == "mtllib":
            mtllib = os.path.join(os.path.dirname(path), w[1])
    mats, name = {}, None
    if mtllib and os.path.exists(mtllib):
        for line in open(mtllib):
            w = line.split()
            if not w:
                continue
            if w[0] == "newmtl":
                name = w[1]
                mats[name] = {"Kd": [0.8] * 3, "Ke": [0.0] * 3}
            elif w[0] in ("Kd", "Ke") and name:
                mats[name][w[0]] = [float(x) for x in w[1:4]]
    return verts, groups, mats


def write_ply(path, V, F):
    import numpy as np
    with open(path, "wb") as f:
        f.write((f"ply\nformat binary_little_endian 1.0\nelement vertex {len(V)}\nproperty float x\n"
                 f"property float y\nproperty float z\nelement face {len(F)}\n"
                 f"property list uchar int vertex_indices\nend_header\n").encode())
        f.write(np.asarray(V, dtype="<f4").tobytes())
        rec = np.zeros(len(F), dtype=[("n", "u1"), ("i", "<i4", 3)])
        rec["n"] = 3
        rec["i"] = F
        f.write(rec.tobytes())


def mitsuba_dict(mi, obj, cam, res, max_depth, work):
    """The scene as a Mitsuba dict with one PLY shape per usemtl group (face normals)."""
    import numpy as np
    verts, groups, mats = load_obj(obj)
    V = np.array(verts, dtype=np.float32)
    d = {"type": "scene",
         "integrator": {"type": "path", "max_depth": max_depth, "rr_depth": 5},
         "sensor": {"type": "perspective", "fov": cam["fov"], "fov_axis": cam["axis"],
                    "to_world": mi.ScalarTransform4f().look_at(origin=cam["origin"], target=cam["target"], up=cam["up"]),
                    "film": {"type": "hdrfilm", "width": res, "height": res, "rfilter": {"type": "box"},
                             "pixel_format": "rgb"},
                    "sampler": {"type": "independent", "sample_count": 1}}}
    base = os.path.splitext(os.path.basename(obj))[0]
    for gi, (name, faces) in enumerate(groups.items()):
        m = mats.get(name, {"Kd": [0.8] * 3, "Ke": [0.0] * 3})
        F = np.array(faces, dtype=np.int64)
        used = np.unique(F)
        remap = np.zeros(len(V), dtype=np.int64)
        remap[used] = np.arange(len(used))
        ply = os.path.join(work, f"{base}_{abs(hash(obj))}_{gi}.ply")
        if not os.path.exists(ply):
            write_ply(ply, V[used], remap[F])
        s = {"type": "ply", "filename": ply, "face_normals": True,
             "bsdf": {"type": "twosided", "material": {"type": "diffuse",
                                                        "reflectance": {"type": "rgb", "value": m["Kd"]}}}}
        if max(m["Ke"]) > 0:
            s["emitter"] = {"type": "area", "radiance": {"type": "rgb", "value": m["Ke"]}}
        d[f"shape{gi}"] = s
    return d


def mitsuba_render(mi, scene_dict, spp, seed, out_exr):
    """Renders in passes of at most 64 spp with different seeds (as the references were made);
    returns seconds (scene load + render + write)."""
    import numpy as np
    t0 = time.perf_counter()
    scene = mi.load_dict(scene_dict)
    acc, done, k = None, 0, 0
    while done < spp:
        n = min(64, spp - done)
        img = np.array(mi.render(scene, spp=n, seed=seed * 100003 + k))
        acc = img * n if acc is None else acc + img * n
        done += n
        k += 1
    mi.Bitmap((acc / spp).astype(np.float32)).write(out_exr)
    return time.perf_counter() - t0


# ------------------------------------------------------------------------------------------
# ooc

def run(cmd, **kw):
    env = dict(os.environ, XDG_RUNTIME_DIR=os.environ.get("XDG_RUNTIME_DIR", "/tmp"), OOC_LOG_LEVEL="warn")
    t0 = time.perf_counter()
    p = subprocess.run(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)
    dt = time.perf_counter() - t0
    if p.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({p.returncode}):\n{p.stderr[-2000:]}")
    return p.stdout, dt


def compare(build, test, ref):
    out, _ = run([os.path.join(build, "ooc-shade"), "compare", test, ref, "--json"])
    return json.loads(out)


def downsample(src, dst, factor):
    import numpy as np
    import mitsuba as mi
    a = np.array(mi.Bitmap(src))[..., :3].astype(np.float64)
    h, w = a.shape[0] // factor, a.shape[1] // factor
    a = a[:h * factor, :w * factor].reshape(h, factor, w, factor, 3).mean(axis=(1, 3))
    mi.Bitmap(a.astype(np.float32)).write(dst)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--build", required=True, help="build directory with ooc-prep and ooc-shade")
    ap.add_argument("--out", default=os.path.join(SOURCE, "docs"))
    ap.add_argument("--work", default=None, help="scratch directory (default: a temporary one)")
    ap.add_argument("--res", type=int, default=128)
    ap.add_argument("--scenes", default="cornell-box,cornell-box-measured,bunny-box,cornell-box-gi,"
                    "cornell-box-measured-gi")
    ap.add_argument("--vpls", default="1000,3000,10000,30000,100000")
    ap.add_argument("--errors", default="0.1,0.05,0.02,0.01,0.005,0.002")
    ap.add_argument("--sweep-vpls", type=int, default=10000, help="VPL count of the --error sweep")
    ap.add_argument("--exact-max", type=int, default=10000, help="largest VPL count rendered with --exact")
    ap.add_argument("--spp", default="1,4,16,64,256")
    ap.add_argument("--ref-spp", type=int, default=2048, help="Mitsuba reference spp for bunny-box")
    ap.add_argument("--rule-vpls", default="1000,1500,2000,3000,5000,10000,30000,100000", help="the rule's VPL counts")
    ap.add_argument("--rule-spp", type=int, default=9, help="the rule's --spp (with --adaptive-spp; 16 before 2026-12-24)")
    ap.add_argument("--rule-scale", type=float, default=600,
                    help="the rule's --error is min(--rule-max-error, this / --vpls) (1000 before 2026-12-25, "
                    "then 500 until the stratified cluster estimate)")
    ap.add_argument("--rule-max-error", type=float, default=0.5, help="(1 before 2026-12-25, then 0.3)")
    ap.add_argument("--rule-light-depth", type=int, default=0,
                    help="the rule's ooc-prep --initial-light-depth (2, the default, before 2026-12-25)")
    ap.add_argument("--baseline", default=None,
                    help="an older build directory (ooc-prep, ooc-shade) whose rule runs beside this one's")
    ap.add_argument("--baseline-rule", default="500,0.3,0",
                    help="SCALE,MAX_ERROR,LIGHT_DEPTH of the baseline's rule (default the rule before the "
                    "stratified cluster estimate; 1000,1,2 before 2026-12-25, whose depth 2 is passed as no "
                    "flag, which older builds do not know)")
    ap.add_argument("--repeat", type=int, default=1, help="runs of each rule point (the least time is kept)")
    ap.add_argument("--seeds", type=int, default=1,
                    help="prep seeds of each rule point (--seed 1..K); error, bias and times are their means")
    ap.add_argument("--variant", default="llvm_ad_rgb")
    ap.add_argument("--quick", action="store_true", help="a smoke run: few settings")
    a = ap.parse_args()
    if a.quick:
        a.vpls, a.errors, a.spp, a.ref_spp, a.sweep_vpls, a.exact_max = "1000,3000", "0.1,0.01", "1,4", 64, 1000, 1000
        a.rule_vpls = "1000,3000"
    if a.variant.startswith("llvm") and "DRJIT_LIBLLVM_PATH" not in os.environ and os.path.exists(LLVM):
        os.environ["DRJIT_LIBLLVM_PATH"] = LLVM
    import mitsuba as mi
    mi.set_variant(a.variant)
    work = a.work or tempfile.mkdtemp(prefix="ooc_accuracy_")
    os.makedirs(work, exist_ok=True)
    os.makedirs(a.out, exist_ok=True)
    build = os.path.abspath(a.build)
    baseline = os.path.abspath(a.baseline) if a.baseline else None
    scenes = scene_table(work, a.res)
    vpl_counts = [int(x) for x in a.vpls.split(",") if x]
    errors = [float(x) for x in a.errors.split(",")]
    rows = []
    t_start = time.perf_counter()

    def add(scene, knob, setting, vpls, error, prep_s, shade_s, m_exact, m_ref):
        row = dict(scene=scene, knob=knob, setting=setting, vpls=vpls, error=error, prep_s=round(prep_s, 3),
                   shade_s=round(shade_s, 3), time_s=round(prep_s + shade_s, 3))
        for key in ("relmse", "rmse", "mean_rel_bias"):
            row[f"lightcut_{key}"] = m_exact.get(key, "") if m_exact else ""
            row[f"ref_{key}"] = m_ref[key]
        rows.append(row)
        log(f"  {scene:22s} {knob:7s} {setting:>10s}  prep {prep_s:6.2f} s  shade {shade_s:6.2f} s  "
            f"relmse {m_ref['relmse']:.4g}  bias {m_ref['mean_rel_bias']:+.4f}"
            + (f"  cut relmse {m_exact['relmse']:.3g}" if m_exact else ""))

    for name in a.scenes.split(","):
        sc = scenes[name]
        log(f"{name}:")
        cam, bounces = sc["cam"], sc["bounces"]
        max_depth = sc.get("max_depth", bounces + 2)
        # The reference at RES: the shipped 256² one reduced 2x2, or Mitsuba at --ref-spp.
        ref = os.path.join(work, f"{name}_ref.exr")
        if sc["ref"]:
            downsample(sc["ref"], ref, 256 // a.res)
        elif not os.path.exists(ref):
            d = mitsuba_dict(mi, sc["obj"], cam, a.res, max_depth, work)
            secs = mitsuba_render(mi, d, a.ref_spp, 7919, ref)
            log(f"  reference: mitsuba {a.variant} {a.ref_spp} spp at {a.res}², {secs:.1f} s")
        # Mitsuba's spp sweep (seeds differ from the reference's).
        d = mitsuba_dict(mi, sc["obj"], cam, a.res, max_depth, work)
        for spp in [int(x) for x in a.spp.split(",")]:
            out = os.path.join(work, f"{name}_mi_{spp}.exr")
            secs = min(mitsuba_render(mi, d, spp, 1, out) for _ in range(a.repeat))
            add(name, "mitsuba", f"{spp}spp", 0, "", 0.0, secs, None, compare(build, out, ref))
        def prep(arch, n, extra=(), b=build):
            o, c = cam["origin"], cam["target"]
            _, secs = run([os.path.join(b, "ooc-prep"), "build", sc["obj"], "-o", arch,
                           "--eye", ",".join(map(str, o)), "--target", ",".join(map(str, c)),
                           "--up", ",".join(map(str, cam["up"])), "--fov", str(cam["fov"]),
                           "--fov-axis", cam["axis"], "--resolution", f"{a.res}x{a.res}",
                           "--vpls", str(n), "--bounces", str(bounces), *extra])
            return secs

        # The rule: antialiased adaptive samples, a coarse lightcut threshold, more VPLs for less error.
        # With --baseline, the older build's rule runs beside this one's, point by point, each
        # prep and render --repeat times in turn (the least time of each kept), so both see the
        # same machine.
        builds = [("rule", build)] + ([("baseline", baseline)] if baseline else [])
        bs = a.baseline_rule.split(",")
        rules = {"rule": (a.rule_scale, a.rule_max_error, a.rule_light_depth),
                 "baseline": (float(bs[0]), float(bs[1]), int(bs[2]))}
        # With --seeds K, every rule point is prepped with --seed 1..K and its error and times
        # are the means over the seeds: at a few thousand VPLs one seed's error varies by 2x
        # and more (where its VPLs land), so a single seed says little about the rule.
        for n in [int(x) for x in a.rule_vpls.split(",") if x]:
            errors_at = {knob: min(rules[knob][1], rules[knob][0] / n) for knob, _ in builds}
            depth_args = {knob: () if rules[knob][2] == 2 else ("--initial-light-depth", str(rules[knob][2]))
                          for knob, _ in builds}
            per_seed = {knob: [] for knob, _ in builds}
            for seed in range(1, a.seeds + 1):
                best = {}
                for k in range(a.repeat):
                    for knob, b in builds:
                        arch = os.path.join(work, f"{name}_{knob}_{n}_s{seed}.ooc")
                        prep_s = prep(arch, n, ("--spp", str(a.rule_spp), "--adaptive-spp", "--seed", str(seed),
                                                *depth_args[knob]), b)
                        out = os.path.join(work, f"{name}_{knob}_{n}_s{seed}.exr")
                        _, shade_s = run([os.path.join(b, "ooc-shade"), "render", arch, "-o", out,
                                          "--error", f"{errors_at[knob]:.4g}"])
                        p0, s0 = best.get(knob, (1e30, 1e30))
                        best[knob] = (min(p0, prep_s), min(s0, shade_s))
                for knob, _ in builds:
                    out = os.path.join(work, f"{name}_{knob}_{n}_s{seed}.exr")
                    per_seed[knob].append((*best[knob], compare(build, out, ref)))
            for knob, _ in builds:
                runs = per_seed[knob]
                mean = lambda v: sum(v) / len(v)
                m_ref = {key: mean([r[2][key] for r in runs]) for key in ("relmse", "rmse", "mean_rel_bias")}
                if a.seeds > 1:
                    log(f"  {name} {knob} {n} VPLs: relMSE per seed " + ", ".join(f"{r[2]['relmse']:.3g}" for r in runs))
                add(name, knob, f"{n}", n, round(errors_at[knob], 4), mean([r[0] for r in runs]), mean([r[1] for r in runs]),
                    None, m_ref)
        # ooc at one sample per pixel centre: prep per VPL count, then --exact (up to --exact-max)
        # and the --error values.
        for n in vpl_counts:
            arch = os.path.join(work, f"{name}_{n}.ooc")
            prep_s = prep(arch, n)
            exact = None
            if n <= a.exact_max:
                exact = os.path.join(work, f"{name}_{n}_exact.exr")
                _, shade_s = run([os.path.join(build, "ooc-shade"), "render", arch, "-o", exact, "--exact"])
                add(name, "exact", f"{n}", n, "", prep_s, shade_s, None, compare(build, exact, ref))
            sweep = errors if n == a.sweep_vpls else [0.01]
            for e in sweep:
                out = os.path.join(work, f"{name}_{n}_e{e}.exr")
                _, shade_s = run([os.path.join(build, "ooc-shade"), "render", arch, "-o", out, "--error", str(e)])
                m_exact = compare(build, out, exact) if exact else None
                if e == 0.01:
                    add(name, "vpls", f"{n}", n, e, prep_s, shade_s, m_exact, compare(build, out, ref))
                if n == a.sweep_vpls:
                    add(name, "error", f"{e}", n, e, prep_s, shade_s, m_exact, compare(build, out, ref))

    csv_path = os.path.join(a.out, "accuracy.csv")
    with open(csv_path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0].keys()))
        w.writeheader()
        w.writerows(rows)
    log(f"wrote {csv_path} ({len(rows)} rows, {time.perf_counter() - t_start:.0f} s)")
    equal_error_table(rows, a)
    plot(rows, os.path.join(a.out, "accuracy.png"), a)


def equal_error_table(rows, a):
    """For Mitsuba's relMSE at 16, 64 and 256 spp: the rule's fastest setting at or below it."""
    print("| scene | Mitsuba | its relMSE | its s | rule setting | relMSE | bias | prep + shade s | shade s | "
          "ratio (prep + shade) | ratio (shade) |")
    print("|---|---|---:|---:|---|---:|---:|---:|---:|---:|---:|")
    for name, knob in ((n, k) for n in dict.fromkeys(r["scene"] for r in rows) for k in ("rule", "baseline")):
        rule = [r for r in rows if r["scene"] == name and r["knob"] == knob]
        if not rule:
            continue
        for spp in (16, 64, 256):
            mi_row = next((r for r in rows if r["scene"] == name and r["knob"] == "mitsuba"
                           and r["setting"] == f"{spp}spp"), None)
            if mi_row is None:
                continue
            target = mi_row["ref_relmse"]
            ok = sorted((r for r in rule if r["ref_relmse"] <= target), key=lambda r: r["time_s"])
            if ok:
                r = ok[0]
                print(f"| {name}{' (baseline)' if knob == 'baseline' else ''} | {spp} spp | {target:.2g} | {mi_row['time_s']:.2f} | --vpls {r['vpls']} --error {r['error']:g} | "
                      f"{r['ref_relmse']:.2g} | {100 * r['ref_mean_rel_bias']:+.2f}% | {r['time_s']:.2f} | "
                      f"{r['shade_s']:.2f} | {r['time_s'] / mi_row['time_s']:.2f} | "
                      f"{r['shade_s'] / mi_row['time_s']:.2f} |")
            else:
                best = min(rule, key=lambda r: r["ref_relmse"]) if rule else None
                print(f"| {name}{' (baseline)' if knob == 'baseline' else ''} | {spp} spp | {target:.2g} | {mi_row['time_s']:.2f} | not reached"
                      + (f" (best: --vpls {best['vpls']}, {best['ref_relmse']:.2g})" if best else "")
                      + " | | | | | | |")


def plot(rows, path, a):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker
    names = list(dict.fromkeys(r["scene"] for r in rows))
    fig, axes = plt.subplots(1, len(names), figsize=(5.2 * len(names), 4.4), squeeze=False)
    style = {"mitsuba": ("k", "s", "Mitsuba 3 path tracer (spp)"),
             "rule": ("C3", "v", f"rule: --spp {a.rule_spp} --adaptive-spp --initial-light-depth {a.rule_light_depth}, "
                      f"--vpls N, --error min({a.rule_max_error:g}, {a.rule_scale:g}/N)"),
             "baseline": ("C7", "v", f"--baseline build, its rule (--baseline-rule {a.baseline_rule})"),
             "vpls": ("C0", "o", "--vpls (--error 0.01, --spp 1)"),
             "error": ("C1", "^", f"--error (--vpls {a.sweep_vpls})"), "exact": ("C2", "D", "--exact (--vpls)")}
    for ax, name in zip(axes[0], names):
        for knob, (color, marker, label) in style.items():
            pts = sorted((r["time_s"], r["ref_relmse"], r["setting"]) for r in rows
                         if r["scene"] == name and r["knob"] == knob)
            if not pts:
                continue
            ax.loglog([p[0] for p in pts], [p[1] for p in pts], color=color, marker=marker, label=label)
            for t, e, s in pts:
                ax.annotate(s, (t, e), fontsize=6, xytext=(3, 3), textcoords="offset points", color=color)
        ax.set_title(f"{name} ({a.res}x{a.res})")
        ax.set_xlabel("time, s (ooc: prep + shade; Mitsuba: load + render)")
        ax.set_ylabel("relMSE vs path-traced reference")
        ax.grid(True, which="both", alpha=0.3)
        # Log axes label their minor ticks too, which overprint each other across a decade or two.
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    log(f"wrote {path}")


if __name__ == "__main__":
    main()
