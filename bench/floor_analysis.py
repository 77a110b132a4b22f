#!/usr/bin/env python3
"""What the error floor is made of: per-pixel error maps of ooc renders against a Mitsuba reference.

For bunny-box (or another scene of accuracy_bench.py) at RES x RES:
  - two Mitsuba references at --ref-spp with different seeds (A is accuracy_bench's, seed 7919;
    B seed 4243): relMSE(A, B) is twice the reference's own noise, and (A + B) / 2 is a reference
    with half of it;
  - ooc renders (prep --spp SPP [--adaptive-spp], --vpls N for each N, render --exact or --error E),
    optionally with several prep seeds: relMSE between two seeds is twice the VPL noise, and the
    error of the seeds' mean against the reference shows what does not average out (bias);
  - region masks from Mitsuba rays (SUB x SUB sub-samples per pixel): emitter pixels (all
    sub-samples on the emitter), emitter edges (some), the bunny's silhouette (sub-samples on
    the bunny and on another shape), creases (one shape, normals differ: the box's corners),
    contact (the pixel centre's point within --contact, or 0.3 of it, of another surface, by 16
    rays over its hemisphere: where the geometry term's bound d_min acts), bunny, bunny contact,
    walls;
  - with --aovs' emission layer: the same image with each pixel's emission replaced by Ke x its
    exact coverage (32 x 32 Mitsuba rays), i.e. what the emitter edges cost;
  - per region: pixels, its share of the image's relMSE sum, its own relMSE and mean bias, the
    largest |d| and where it is.
Prints a table per render and writes WORK/floor.json and error maps (WORK/errmap_*.exr: the
per-pixel relative squared error d^2 / (ref^2 + 0.01), channel-averaged).

Usage: floor_analysis.py --build BUILD --work DIR [--scene bunny-box] [--res 256] [--vpls 3000,10000]
       [--mode exact|error:0.01] [--spp 16] [--no-adaptive] [--seeds 1,2] [--ref-spp 2048]
"""
import argparse
import json
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import accuracy_bench as ab  # noqa: E402

EPS = 0.01  # the relMSE metric's epsilon (../shared/scenes/README.md)


def load_rgb(path):
    import mitsuba as mi
    import numpy as np
    return np.array(mi.Bitmap(path))[..., :3].astype(np.float64)


def load_layer(path, name):
    """An EXR layer (e.g. 'emission') as H x W x C, via Mitsuba's Bitmap.split()."""
    import mitsuba as mi
    import numpy as np
    for key, bmp in mi.Bitmap(path).split():
        if key == name:
            return np.array(bmp).astype(np.float64)
    return None


def region_masks(mi, sc, res, sub, contact):
    """Region label per pixel from SUB x SUB rays per pixel through the Mitsuba scene."""
    import drjit as dr
    import numpy as np
    d = ab.mitsuba_dict(mi, sc["obj"], sc["cam"], res, 3, WORK)
    scene = mi.load_dict(d)
    sensor = scene.sensors()[0]
    shapes = scene.shapes()
    emitter_ids = {i for i, s in enumerate(shapes) if s.is_emitter()}
    # Which shape is the bunny: the one with the most triangles.
    counts = [s.face_count() for s in shapes]
    bunny_id = int(np.argmax(counts)) if max(counts) > 1000 else -1
    ys, xs, sy, sx = np.meshgrid(np.arange(res), np.arange(res), np.arange(sub), np.arange(sub), indexing="ij")
    u = ((xs + (sx + 0.5) / sub) / res).ravel()
    v = ((ys + (sy + 0.5) / sub) / res).ravel()
    ray, _ = sensor.sample_ray(0.0, 0.5, mi.Point2f(mi.Float(u.astype(np.float32)), mi.Float(v.astype(np.float32))),
                               mi.Point2f(0.5, 0.5))
    si = scene.ray_intersect(ray)
    valid = np.array(si.is_valid())
    raw = np.array(dr.reinterpret_array(mi.UInt32, si.shape))
    ptrs = np.array(dr.reinterpret_array(mi.UInt32, mi.ShapePtr(shapes)))
    sid = np.full(len(u), -1)
    for i, q in enumerate(ptrs):
        sid[raw == q] = i
    sid = np.where(valid, sid, -1).reshape(res, res, sub * sub)
    n = np.array(si.n).T.reshape(res, res, sub * sub, 3)
    is_em = np.isin(sid, list(emitter_ids))
    em_all, em_any = is_em.all(axis=2), is_em.any(axis=2)
    same_shape = (sid == sid[..., :1]).all(axis=2)
    same_normal = (np.einsum("hwsc,hwc->hws", n, n[:, :, 0]) > 0.95).all(axis=2)
    on_bunny = (sid == bunny_id).all(axis=2)
    # Contact: the distance from the pixel centre's point to the nearest other surface, by rays
    # over the hemisphere (16 directions, cosine-spread).
    cu = ((np.arange(res)[None, :] + 0.5) / res * np.ones((res, 1))).ravel()
    cv = ((np.arange(res)[:, None] + 0.5) / res * np.ones((1, res))).ravel()
    cray, _ = sensor.sample_ray(0.0, 0.5, mi.Point2f(mi.Float(cu.astype(np.float32)), mi.Float(cv.astype(np.float32))),
                                 mi.Point2f(0.5, 0.5))
    csi = scene.ray_intersect(cray)
    p = np.array(csi.p).T
    cn = np.array(csi.n).T
    wi = -np.array(cray.d).T
    cn = np.where((np.sum(cn * wi, axis=1) < 0)[:, None], -cn, cn)
    mind = np.full(res * res, np.inf)
    k = 0
    for a in range(4):
        for b in range(4):
            r1, r2 = (a + 0.5) / 4, (b + 0.5) / 4
            local = np.array([np.cos(2 * np.pi * r1) * np.sqrt(r2), np.sin(2 * np.pi * r1) * np.sqrt(r2), np.sqrt(1 - r2)])
            t1 = np.cross(cn, np.where(np.abs(cn[:, :1]) > 0.9, [[0, 1, 0]], [[1, 0, 0]]))
            t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
            t2 = np.cross(cn, t1)
            dd = local[0] * t1 + local[1] * t2 + local[2] * cn
            o = p + 1e-4 * cn
            r = mi.Ray3f(mi.Point3f(*[mi.Float(o[:, i].astype(np.float32)) for i in range(3)]),
                         mi.Vector3f(*[mi.Float(dd[:, i].astype(np.float32)) for i in range(3)]))
            h = scene.ray_intersect(r)
            t = np.where(np.array(h.is_valid()), np.array(h.t), np.inf)
            mind = np.minimum(mind, t)
            k += 1
    mind = mind.reshape(res, res)
    any_bunny = (sid == bunny_id).any(axis=2)
    label = np.full((res, res), "walls", dtype=object)
    label[mind < contact] = f"contact < {contact:g}"
    label[mind < 0.3 * contact] = f"contact < {0.3 * contact:g}"
    label[~same_normal & ~on_bunny] = "crease"
    label[on_bunny] = "bunny"
    label[on_bunny & (mind < contact)] = "bunny contact"
    label[~same_shape & any_bunny] = "bunny silhouette"
    label[em_any & ~em_all] = "emitter edge"
    label[em_all] = "emitter"
    return label


def emitter_coverage(mi, sc, res, label, sub=32):
    """Per pixel: the fraction of 32 x 32 rays that see an emitter's front, over the rows within
    3 pixels of an emitter pixel of `label`; and the emitters' radiance Ke (one emitter assumed)."""
    import numpy as np
    rows = np.where(np.isin(label, ["emitter", "emitter edge"]).any(axis=1))[0]
    cov = np.zeros((res, res))
    if len(rows) == 0:
        return cov, np.zeros(3)
    y0, y1 = max(0, rows.min() - 3), min(res, rows.max() + 4)
    scene = mi.load_dict(ab.mitsuba_dict(mi, sc["obj"], sc["cam"], res, 3, WORK))
    sensor = scene.sensors()[0]
    ys, xs, sy, sx = np.meshgrid(np.arange(y0, y1), np.arange(res), np.arange(sub), np.arange(sub), indexing="ij")
    u = ((xs + (sx + 0.5) / sub) / res).ravel().astype(np.float32)
    v = ((ys + (sy + 0.5) / sub) / res).ravel().astype(np.float32)
    ray, _ = sensor.sample_ray(0.0, 0.5, mi.Point2f(mi.Float(u), mi.Float(v)), mi.Point2f(0.5, 0.5))
    si = scene.ray_intersect(ray)
    front = np.sum(np.array(si.n).T * np.array(ray.d).T, axis=1) < 0
    em = np.array(si.shape.is_emitter()) & np.array(si.is_valid()) & front
    cov[y0:y1] = em.reshape(y1 - y0, res, sub * sub).mean(axis=2)
    _, _, mats = ab.load_obj(sc["obj"])
    ke = next((np.array(m["Ke"]) for m in mats.values() if max(m["Ke"]) > 0), np.zeros(3))
    return cov, ke


def stats(test, ref, label, regions, norm=None):
    """relMSE and bias of test against ref, per region; norm: the image whose square (+ EPS)
    divides d^2 (default ref; the reference when two renders are compared with each other)."""
    import numpy as np
    d = test - ref
    norm = ref if norm is None else norm
    rel = (d * d / (norm * norm + EPS)).mean(axis=2)
    total = rel.sum()
    out = {"relmse": float(rel.mean()), "mean_rel_bias": float((test.mean() - ref.mean()) / ref.mean()),
           "max_abs": float(np.abs(d).max())}
    iy, ix, ic = np.unravel_index(np.argmax(np.abs(d)), d.shape)
    out["max_abs_at"] = dict(x=int(ix), y=int(iy), c=int(ic), region=str(label[iy, ix]),
                             test=float(test[iy, ix, ic]), ref=float(ref[iy, ix, ic]))
    per = {}
    for r in regions:
        m = label == r
        if not m.any():
            continue
        per[r] = dict(pixels=int(m.sum()), share=float(rel[m].sum() / total), relmse=float(rel[m].mean()),
                      bias=float((test[m].sum() - ref[m].sum()) / ref[m].sum()),
                      contribution=float(rel[m].sum() / rel.size))
    out["regions"] = per
    return out, rel


def print_stats(name, s):
    print(f"\n{name}: relMSE {s['relmse']:.3e}  bias {100 * s['mean_rel_bias']:+.2f}%  max_abs {s['max_abs']:.3g} "
          f"at ({s['max_abs_at']['x']},{s['max_abs_at']['y']}) {s['max_abs_at']['region']} "
          f"test {s['max_abs_at']['test']:.3g} ref {s['max_abs_at']['ref']:.3g}")
    print(f"  {'region':18s} {'pixels':>7s} {'share':>7s} {'relMSE*':>9s} {'own relMSE':>10s} {'bias':>8s}")
    for r, v in s["regions"].items():
        print(f"  {r:18s} {v['pixels']:7d} {100 * v['share']:6.1f}% {v['contribution']:9.2e} {v['relmse']:10.2e} "
              f"{100 * v['bias']:+7.2f}%")


WORK = None


def main():
    global WORK
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--build", required=True)
    ap.add_argument("--work", required=True)
    ap.add_argument("--scene", default="bunny-box")
    ap.add_argument("--res", type=int, default=256)
    ap.add_argument("--vpls", default="3000")
    ap.add_argument("--mode", default="exact", help="exact, or error:E for --error E")
    ap.add_argument("--spp", type=int, default=16)
    ap.add_argument("--no-adaptive", action="store_true")
    ap.add_argument("--seeds", default="1")
    ap.add_argument("--ref-spp", type=int, default=2048)
    ap.add_argument("--sub", type=int, default=6, help="sub-samples per pixel side for the region masks")
    ap.add_argument("--contact", type=float, default=0.1, help="contact distance, scene units")
    ap.add_argument("--prep-extra", default="", help="extra ooc-prep build arguments")
    ap.add_argument("--tag", default="")
    ap.add_argument("--variant", default="llvm_ad_rgb")
    a = ap.parse_args()
    import numpy as np
    if a.variant.startswith("llvm") and "DRJIT_LIBLLVM_PATH" not in os.environ and os.path.exists(ab.LLVM):
        os.environ["DRJIT_LIBLLVM_PATH"] = ab.LLVM
    import mitsuba as mi
    mi.set_variant(a.variant)
    WORK = os.path.abspath(a.work)
    os.makedirs(WORK, exist_ok=True)
    build = os.path.abspath(a.build)
    sc = ab.scene_table(WORK, a.res)[a.scene]
    cam, bounces = sc["cam"], sc["bounces"]
    max_depth = sc.get("max_depth", bounces + 2)
    refs = {}
    for tag, seed in (("A", 7919), ("B", 4243)):
        path = os.path.join(WORK, f"{a.scene}_ref.exr" if tag == "A" else f"{a.scene}_refB.exr")
        if sc["ref"] and tag == "A":
            ab.downsample(sc["ref"], path, 256 // a.res)
        elif not os.path.exists(path):
            d = ab.mitsuba_dict(mi, sc["obj"], cam, a.res, max_depth, WORK)
            secs = ab.mitsuba_render(mi, d, a.ref_spp, seed, path)
            ab.log(f"reference {tag}: {a.ref_spp} spp, seed {seed}, {secs:.1f} s")
        refs[tag] = load_rgb(path)
    ref = refs["A"]
    ref_ab = 0.5 * (refs["A"] + refs["B"])
    mask_path = os.path.join(WORK, f"{a.scene}_{a.res}_{a.sub}_{a.contact:g}_regions_v2.npy")
    if os.path.exists(mask_path):
        label = np.load(mask_path, allow_pickle=True)
    else:
        label = region_masks(mi, sc, a.res, a.sub, a.contact)
        np.save(mask_path, label)
    regions = ["emitter", "emitter edge", "bunny silhouette", "crease", f"contact < {0.3 * a.contact:g}",
               f"contact < {a.contact:g}", "bunny contact", "bunny", "walls"]
    report = {}
    s, _ = stats(refs["B"], refs["A"], label, regions)
    print_stats("reference B vs A (twice the reference's noise)", s)
    report["refB_vs_refA"] = s
    for n in [int(x) for x in a.vpls.split(",") if x]:
        imgs = []
        for seed in [int(x) for x in a.seeds.split(",")]:
            tag = f"{a.scene}_{a.res}_{n}_s{seed}_spp{a.spp}{'' if a.no_adaptive else 'a'}{a.tag}"
            arch = os.path.join(WORK, tag + ".ooc")
            if not os.path.exists(arch):
                o, c = cam["origin"], cam["target"]
                extra = ["--spp", str(a.spp)] + ([] if a.no_adaptive or a.spp == 1 else ["--adaptive-spp"])
                ab.run([os.path.join(build, "ooc-prep"), "build", sc["obj"], "-o", arch,
                        "--eye", ",".join(map(str, o)), "--target", ",".join(map(str, c)),
                        "--up", ",".join(map(str, cam["up"])), "--fov", str(cam["fov"]),
                        "--fov-axis", cam["axis"], "--resolution", f"{a.res}x{a.res}", "--vpls", str(n),
                        "--bounces", str(bounces), "--seed", str(seed), *extra, *a.prep_extra.split()])
            out = os.path.join(WORK, f"{tag}_{a.mode.replace(':', '')}.exr")
            if not os.path.exists(out):
                mode = ["--exact"] if a.mode == "exact" else ["--error", a.mode.split(":")[1]]
                _, secs = ab.run([os.path.join(build, "ooc-shade"), "render", arch, "-o", out, "--aovs", *mode])
                ab.log(f"{tag}: render {a.mode} {secs:.1f} s")
            img = load_rgb(out)
            imgs.append(img)
            s, rel = stats(img, ref, label, regions)
            print_stats(f"{tag} {a.mode} vs reference A", s)
            report[f"{tag}_{a.mode}"] = s
            s2, _ = stats(img, ref_ab, label, regions)
            print(f"  vs (A+B)/2: relMSE {s2['relmse']:.3e}")
            report[f"{tag}_{a.mode}_vsAB"] = s2
            mi.Bitmap(rel.astype(np.float32)).write(os.path.join(WORK, f"errmap_{tag}.exr"))
            emis = load_layer(out, "emission")
            if emis is not None:
                # The same image with each pixel's emission replaced by Ke x its exact coverage
                # (32 x 32 Mitsuba rays): what the image's emitter edges cost.
                cov, ke = emitter_coverage(mi, sc, a.res, label)
                fixed = img - emis + cov[..., None] * ke
                s3, _ = stats(fixed, ref_ab, label, regions)
                print(f"  with the exact emitter coverage: relMSE {s3['relmse']:.3e}, max_abs {s3['max_abs']:.3g}")
                report[f"{tag}_{a.mode}_exact_coverage"] = s3
        if len(imgs) > 1:
            s, _ = stats(imgs[1], imgs[0], label, regions, norm=ref_ab)
            print_stats(f"{n} VPLs: seed 2 vs seed 1 (twice the VPL and jitter noise)", s)
            report[f"{n}_seeds"] = s
            mean = sum(imgs) / len(imgs)
            s, _ = stats(mean, ref_ab, label, regions)
            print_stats(f"{n} VPLs: mean of {len(imgs)} seeds vs (A+B)/2", s)
            report[f"{n}_mean"] = s
    with open(os.path.join(WORK, f"floor{a.tag}.json"), "w") as f:
        json.dump(report, f, indent=1)


if __name__ == "__main__":
    main()
