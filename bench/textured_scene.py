#!/usr/bin/env python3
"""The textured test scene and its Mitsuba 3 reference (tests/data/textured-scene/).

A floor with a checkerboard (PNG, repeat, KHR_texture_transform scale 2), a box with a second
texture (JPEG, mirrored repeat, a rotated and offset KHR_texture_transform) and a back wall with
the checkerboard again (clamp to edge, coordinates beyond [0, 1]) under a small area light, as
a glTF for ooc (`scene.gltf`, buffers embedded, images beside it) and the same scene as a
Mitsuba 3 XML (`scene.xml` with one PLY per object, the same image files, `bitmap` textures with
the glTF samplers' wrap modes and the texture transforms as `to_uv`).

    python3 bench/textured_scene.py make OUT_DIR
    python3 bench/textured_scene.py reference OUT_DIR [--spp 4096] [--variant llvm_ad_rgb]

`make` writes scene.gltf, checker.png, stripes.jpg, scene.xml and the PLY files. `reference`
renders scene.xml with Mitsuba's path tracer at max_depth 3 (the transport of `ooc-prep build
--bounces 1`), a box pixel filter and the glTF camera, and writes reference.exr (float32 RGB).
Both conventions agree: glTF and Mitsuba's PLY texture coordinates both put (0, 0) at the
image's top-left corner, sRGB texels are decoded to linear before bilinear filtering, and the
to_uv matrix is the same affine map KHR_texture_transform gives (with the rotation direction
of the extension's own example). Needs Pillow and numpy; `reference` needs Mitsuba 3
(llvm_ad_rgb wants DRJIT_LIBLLVM_PATH, e.g. /usr/lib/x86_64-linux-gnu/libLLVM.so.19.1).
"""

import argparse
import base64
import json
import math
import os
import struct
import sys
import time

import numpy as np

RESOLUTION = 64
EYE = (0.0, 1.1, 2.9)
TARGET = (0.0, 0.35, 0.0)
UP = (0.0, 1.0, 0.0)
YFOV_DEG = 42.0
LIGHT_RADIANCE = 12.0

# Texture transforms as (offset, rotation, scale), KHR_texture_transform's parameters.
FLOOR_TRANSFORM = ((0.0, 0.0), 0.0, (2.0, 2.0))
BOX_TRANSFORM = ((0.1, -0.05), 0.3, (1.5, 1.5))
WALL_TRANSFORM = ((-0.25, -0.25), 0.0, (1.5, 1.5))


def checker_image():
    t = np.zeros((64, 64, 3), np.uint8)
    for y in range(64):
        for x in range(64):
            t[y, x] = (230, 196, 64) if ((x // 16) + (y // 16)) % 2 == 0 else (40, 92, 168)
    t[0:16, 0:16] = (200, 40, 40)  # one red square marks the image's top-left corner
    return t


def stripes_image():
    t = np.zeros((64, 64, 3), np.uint8)
    for y in range(64):
        for x in range(64):
            t[y, x] = (int(128 + 100 * math.sin(2 * math.pi * x / 32)), int(40 + 3 * y), 190)
    return t


def quad(p0, p1, p2, p3, uv=((0, 0), (1, 0), (1, 1), (0, 1))):
    """Two triangles (p0 p1 p2, p0 p2 p3), counter-clockwise seen from the front."""
    return [p0, p1, p2, p3], list(uv), [0, 1, 2, 0, 2, 3]


def merge(quads):
    pos, uv, idx = [], [], []
    for p, t, i in quads:
        base = len(pos)
        pos += p
        uv += t
        idx += [base + k for k in i]
    return pos, uv, idx


def box(cx, cz, half, height):
    x0, x1, z0, z1, y0, y1 = cx - half, cx + half, cz - half, cz + half, 0.0, height
    return merge([
        quad((x0, y1, z1), (x1, y1, z1), (x1, y0, z1), (x0, y0, z1)),  # +z, front
        quad((x1, y1, z0), (x0, y1, z0), (x0, y0, z0), (x1, y0, z0)),  # -z
        quad((x1, y1, z1), (x1, y1, z0), (x1, y0, z0), (x1, y0, z1)),  # +x
        quad((x0, y1, z0), (x0, y1, z1), (x0, y0, z1), (x0, y0, z0)),  # -x
        quad((x0, y1, z0), (x1, y1, z0), (x1, y1, z1), (x0, y1, z1)),  # +y, top
    ])


def objects():
    """(name, (positions, uvs, indices)) of every mesh, each triangle counter-clockwise from its front."""
    return [
        ("floor", merge([quad((-1.2, 0, -1.2), (-1.2, 0, 1.2), (1.2, 0, 1.2), (1.2, 0, -1.2),
                              ((0, 0), (0, 1), (1, 1), (1, 0)))])),
        ("box", box(0.25, -0.15, 0.3, 0.6)),
        ("wall", merge([quad((-1.2, 1.6, -1.2), (1.2, 1.6, -1.2), (1.2, 0, -1.2), (-1.2, 0, -1.2))])),
        ("light", merge([quad((-0.3, 1.5, -0.1), (0.3, 1.5, -0.1), (0.3, 1.5, 0.5), (-0.3, 1.5, 0.5))])),
    ]


def khr_matrix(transform):
    """The 2x3 affine map of KHR_texture_transform: T * R * S, R rotating in uv space (v down)."""
    (ox, oy), r, (sx, sy) = transform
    c, s = math.cos(r), math.sin(r)
    return [[c * sx, s * sy, ox], [-s * sx, c * sy, oy]]


def look_at_matrix(eye, target, up):
    """glTF camera node matrix (column-major): right, up, -forward, eye."""
    e, t, u = np.array(eye), np.array(target), np.array(up)
    f = (t - e) / np.linalg.norm(t - e)
    r = np.cross(f, u)
    r /= np.linalg.norm(r)
    v = np.cross(r, f)
    cols = [list(r) + [0], list(v) + [0], list(-f) + [0], list(e) + [1]]
    return [float(x) for col in cols for x in col]


def write_gltf(out, objs):
    buf = bytearray()
    views, accessors, meshes, nodes = [], [], [], []
    mat_of = {"floor": 0, "box": 1, "wall": 2, "light": 3}
    for name, (pos, uv, idx) in objs:
        def add(data, fmt, count, type_, component, target, extra=None):
            while len(buf) % 4:
                buf.append(0)
            offset = len(buf)
            for item in data:
                buf.extend(struct.pack(fmt, *item) if isinstance(item, (list, tuple)) else struct.pack(fmt, item))
            views.append({"buffer": 0, "byteOffset": offset, "byteLength": len(buf) - offset, "target": target})
            a = {"bufferView": len(views) - 1, "componentType": component, "count": count, "type": type_}
            if extra:
                a.update(extra)
            accessors.append(a)
            return len(accessors) - 1
        p = np.array(pos, dtype=np.float64)
        pa = add(pos, "<3f", len(pos), "VEC3", 5126, 34962,
                 {"min": [float(x) for x in p.min(0)], "max": [float(x) for x in p.max(0)]})
        ta = add(uv, "<2f", len(uv), "VEC2", 5126, 34962)
        ia = add(idx, "<H", len(idx), "SCALAR", 5123, 34963)
        meshes.append({"name": name, "primitives": [
            {"attributes": {"POSITION": pa, "TEXCOORD_0": ta}, "indices": ia, "material": mat_of[name]}]})
        nodes.append({"name": name, "mesh": len(meshes) - 1})
    nodes.append({"name": "camera", "camera": 0, "matrix": look_at_matrix(EYE, TARGET, UP)})

    def texinfo(texture, transform):
        (ox, oy), r, (sx, sy) = transform
        return {"index": texture, "extensions": {"KHR_texture_transform": {
            "offset": [ox, oy], "rotation": r, "scale": [sx, sy]}}}

    gltf = {
        "asset": {"version": "2.0", "generator": "bench/textured_scene.py"},
        "extensionsUsed": ["KHR_texture_transform", "KHR_materials_emissive_strength"],
        "scene": 0,
        "scenes": [{"nodes": list(range(len(nodes)))}],
        "nodes": nodes,
        "meshes": meshes,
        "cameras": [{"type": "perspective", "perspective": {
            "yfov": math.radians(YFOV_DEG), "aspectRatio": 1.0, "znear": 0.01}}],
        "materials": [
            {"name": "floor", "pbrMetallicRoughness": {
                "baseColorTexture": texinfo(0, FLOOR_TRANSFORM), "metallicFactor": 0.0},
             "extensions": {}},
            {"name": "box", "pbrMetallicRoughness": {
                "baseColorTexture": texinfo(1, BOX_TRANSFORM), "metallicFactor": 0.0}},
            {"name": "wall", "pbrMetallicRoughness": {
                "baseColorTexture": texinfo(2, WALL_TRANSFORM), "metallicFactor": 0.0}},
            {"name": "light", "pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.8, 0.8, 1], "metallicFactor": 0.0},
             "emissiveFactor": [1, 1, 1],
             "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": LIGHT_RADIANCE}}},
        ],
        # KHR_materials_specular is absent, so a dielectric keeps glTF's f0 = 0.04 specular lobe
        # in ooc; every material here is metallic 0 and the comparison wants pure diffuse, so
        # each material's specular is set to zero below.
        "samplers": [
            {"wrapS": 10497, "wrapT": 10497, "magFilter": 9729},  # REPEAT, LINEAR
            {"wrapS": 33648, "wrapT": 33648, "magFilter": 9729},  # MIRRORED_REPEAT
            {"wrapS": 33071, "wrapT": 33071, "magFilter": 9729},  # CLAMP_TO_EDGE
        ],
        "textures": [{"source": 0, "sampler": 0}, {"source": 1, "sampler": 1}, {"source": 0, "sampler": 2}],
        "images": [{"uri": "checker.png"}, {"uri": "stripes.jpg"}],
        "buffers": [{"byteLength": len(buf),
                     "uri": "data:application/octet-stream;base64," + base64.b64encode(bytes(buf)).decode()}],
        "bufferViews": views,
        "accessors": accessors,
    }
    gltf["extensionsUsed"].append("KHR_materials_specular")
    for m in gltf["materials"]:
        m.setdefault("extensions", {})["KHR_materials_specular"] = {"specularFactor": 0.0}
    with open(os.path.join(out, "scene.gltf"), "w") as f:
        json.dump(gltf, f, indent=1)


def write_ply(path, pos, uv, idx):
    with open(path, "w") as f:
        f.write("ply\nformat ascii 1.0\n")
        f.write(f"element vertex {len(pos)}\nproperty float x\nproperty float y\nproperty float z\n")
        f.write("property float u\nproperty float v\n")
        f.write(f"element face {len(idx) // 3}\nproperty list uchar int vertex_indices\nend_header\n")
        for p, t in zip(pos, uv):
            f.write(f"{p[0]:.9g} {p[1]:.9g} {p[2]:.9g} {t[0]:.9g} {t[1]:.9g}\n")
        for k in range(0, len(idx), 3):
            f.write(f"3 {idx[k]} {idx[k + 1]} {idx[k + 2]}\n")


def bitmap_xml(filename, wrap, transform):
    m = khr_matrix(transform)
    # to_uv: Mitsuba 3.9 applies the 4x4 to the point (u, v, 0, 1), so the 2-D translation goes in
    # the last column (checked by evaluating a bitmap texture at known coordinates).
    value = f"{m[0][0]!r} {m[0][1]!r} 0 {m[0][2]!r}  {m[1][0]!r} {m[1][1]!r} 0 {m[1][2]!r}  0 0 1 0  0 0 0 1"
    return (f'<texture type="bitmap" name="reflectance"><string name="filename" value="{filename}"/>'
            f'<string name="wrap_mode" value="{wrap}"/><string name="filter_type" value="bilinear"/>'
            f'<transform name="to_uv"><matrix value="{value}"/></transform></texture>')


def write_mitsuba(out, objs):
    fmt = lambda v: ",".join(f"{x!r}" for x in v)
    shapes = []
    bsdfs = {
        "floor": bitmap_xml("checker.png", "repeat", FLOOR_TRANSFORM),
        "box": bitmap_xml("stripes.jpg", "mirror", BOX_TRANSFORM),
        "wall": bitmap_xml("checker.png", "clamp", WALL_TRANSFORM),
        "light": '<rgb name="reflectance" value="0.8"/>',
    }
    for name, (pos, uv, idx) in objs:
        write_ply(os.path.join(out, name + ".ply"), pos, uv, idx)
        emitter = (f'<emitter type="area"><rgb name="radiance" value="{LIGHT_RADIANCE!r}"/></emitter>'
                   if name == "light" else "")
        shapes.append(f'  <shape type="ply"><string name="filename" value="{name}.ply"/>'
                      f'<boolean name="face_normals" value="true"/>'
                      f'<bsdf type="twosided"><bsdf type="diffuse">{bsdfs[name]}</bsdf></bsdf>{emitter}</shape>')
    xml = f"""<scene version="3.0.0">
  <integrator type="path"><integer name="max_depth" value="3"/><integer name="rr_depth" value="100"/></integrator>
  <sensor type="perspective">
    <float name="fov" value="{YFOV_DEG!r}"/><string name="fov_axis" value="y"/>
    <transform name="to_world"><lookat origin="{fmt(EYE)}" target="{fmt(TARGET)}" up="{fmt(UP)}"/></transform>
    <sampler type="independent"><integer name="sample_count" value="64"/></sampler>
    <film type="hdrfilm"><integer name="width" value="{RESOLUTION}"/><integer name="height" value="{RESOLUTION}"/>
      <rfilter type="box"/><string name="pixel_format" value="rgb"/></film>
  </sensor>
{chr(10).join(shapes)}
</scene>
"""
    with open(os.path.join(out, "scene.xml"), "w") as f:
        f.write(xml)


def make(out):
    from PIL import Image
    os.makedirs(out, exist_ok=True)
    Image.fromarray(checker_image()).save(os.path.join(out, "checker.png"))
    Image.fromarray(stripes_image()).save(os.path.join(out, "stripes.jpg"), quality=92)
    objs = objects()
    write_gltf(out, objs)
    write_mitsuba(out, objs)
    print(f"wrote {out}/scene.gltf, scene.xml, checker.png, stripes.jpg and the PLY files", file=sys.stderr)


def reference(out, spp, variant):
    import mitsuba as mi
    mi.set_variant(variant)
    t0 = time.time()
    scene = mi.load_file(os.path.join(out, "scene.xml"))
    img = np.array(mi.render(scene, spp=spp), dtype=np.float32)[:, :, :3]
    seconds = time.time() - t0
    path = os.path.join(out, "reference.exr")
    mi.Bitmap(img, pixel_format=mi.Bitmap.PixelFormat.RGB).write(path)
    print(f"wrote {path}: {spp} spp, {variant}, {seconds:.1f} s, mean rgb {img.reshape(-1, 3).mean(0)}",
          file=sys.stderr)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    m = sub.add_parser("make", help="write the glTF, the textures, the Mitsuba XML and PLY files")
    m.add_argument("out")
    r = sub.add_parser("reference", help="render the Mitsuba reference (reference.exr)")
    r.add_argument("out")
    r.add_argument("--spp", type=int, default=65536)
    r.add_argument("--variant", default="llvm_ad_rgb")
    a = ap.parse_args()
    if a.cmd == "make":
        make(a.out)
    else:
        reference(a.out, a.spp, a.variant)


if __name__ == "__main__":
    main()
