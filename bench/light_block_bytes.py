#!/usr/bin/env python3
"""Where the bytes of an archive's light blocks are (issue 19): per field and per level of overlap.

Every submatrix's light subtree is copied into its light block (PACKCHUNKINTOBLOCK), and the
subtrees of different submatrices nest, so one VPL is stored in several blocks. This reads the
archive's index and every light block (kind 9, docs/format.md §1.9) and reports:

- per field: the bytes of each array of the blocks summed (padding between arrays apart), and
  per VPL of the scene (the light chunks' VPL count) and per stored leaf;
- per level of overlap: the leaves stored in k blocks (a VPL is known by its position's bytes,
  which the full and the compact layouts both store as three f32), how many VPLs that is and the
  bytes their copies and the internal nodes above them take (a block's bytes shared out over its
  leaves).

    python3 bench/light_block_bytes.py ARCHIVE.ooc [ARCHIVE2.ooc ...] [--json]

Needs numpy. Reads the archive directly (no ooc binary), so it runs on any archive of format
1.0 to 1.5.
"""
import argparse
import collections
import json
import struct
import sys

import numpy as np

KIND_LIGHTS, KIND_LIGHT_BLOCK = 4, 9
COMPACT = 4  # LightTreeHeader::flags bit kLightTreeCompact (format 1.5)
BOUNCE = 2   # kLightTreeLeafBounce
RAW_NORMALS = 8  # kLightTreeRawNormals (compact blocks with a spot or directional VPL)


def read_index(f):
    f.seek(0)
    h = f.read(64)
    if h[:8] != b"OOCARCH\0":
        sys.exit("not an archive")
    major, minor, count = struct.unpack_from("<HHI", h, 8)
    index_offset = struct.unpack_from("<Q", h, 40)[0]
    f.seek(index_offset)
    raw = f.read(72 * count)
    entries = []
    for i in range(count):
        kind, _flags, cid, desc, size, items = struct.unpack_from("<IIQQQQ", raw, 72 * i)
        entries.append((kind, cid, (desc & ((1 << 56) - 1)) + 64, size, items))
    return (major, minor), entries


def fields(h, n, m, size):
    """(name, offset, bytes) of the block's arrays."""
    flags = h[3]
    if flags & COMPACT:
        out = [("leaf_energy", h[4], 4 * n), ("leaf_position", h[5], 12 * n),
               ("leaf_normal", h[6], (12 if flags & RAW_NORMALS else 4) * n),
               ("node_energy", h[7], 12 * m), ("node_cone", h[8], 8 * m), ("node_bounds", h[9], 12 * m),
               ("node_links", h[10], 8 * m), ("block_constants", h[11], 32 if m else 0)]
        if flags & BOUNCE:
            out.append(("leaf_direct_bits", h[13], 4 * ((n + 31) // 32)))
    else:
        out = [("leaf_energy", h[4], 12 * n), ("leaf_position", h[5], 12 * n), ("leaf_normal", h[6], 12 * n),
               ("node_energy", h[7], 12 * m), ("node_cone", h[8], 16 * m), ("node_bounds", h[9], 24 * m),
               ("node_children", h[10], 8 * m), ("node_leaf_count", h[11], 4 * m),
               ("node_index", h[12], 8 * (n + m))]
        if flags & BOUNCE:
            out.append(("leaf_bounce", h[13], 4 * n))
    return out


def measure(path):
    with open(path, "rb") as f:
        version, entries = read_index(f)
        vpls = sum(e[4] for e in entries if e[0] == KIND_LIGHTS)
        per_field = collections.OrderedDict()
        layouts = collections.Counter()
        copies = collections.Counter()   # position bytes -> blocks holding it
        block_leaves = []                # (position keys, payload bytes) per block
        payload_total = stored_leaves = 0
        for kind, cid, off, size, items in entries:
            if kind != KIND_LIGHT_BLOCK:
                continue
            f.seek(off)
            p = f.read(size)
            h = struct.unpack_from("<16I", p, 0)
            n, m = h[0], h[1]
            layouts["compact" if h[3] & COMPACT else "full"] += 1
            for name, _o, b in fields(h, n, m, size):
                per_field[name] = per_field.get(name, 0) + b
            per_field["header and padding"] = per_field.get("header and padding", 0) + size - sum(
                b for _n, _o, b in fields(h, n, m, size))
            pos = np.frombuffer(p, dtype=np.uint8, count=12 * n, offset=h[5]).reshape(n, 12)
            keys = pos.view(np.dtype((np.void, 12))).ravel()
            uniq = set(keys.tolist())
            for k in uniq:
                copies[k] += 1
            block_leaves.append((keys, size))
            payload_total += size
            stored_leaves += n
        # Bytes per level of overlap: a block's bytes shared out evenly over its leaves.
        level_vpls = collections.Counter(copies.values())
        level_bytes = collections.Counter()
        for keys, size in block_leaves:
            if len(keys) == 0:
                continue
            share = size / len(keys)
            for k in keys.tolist():
                level_bytes[copies[k]] += share
    return {
        "archive": path, "format": f"{version[0]}.{version[1]}", "vpls": vpls,
        "light_blocks": sum(layouts.values()), "layouts": dict(layouts),
        "stored_leaves": stored_leaves, "distinct_vpls_in_blocks": len(copies),
        "light_block_bytes": payload_total,
        "bytes_per_vpl": payload_total / max(1, vpls), "bytes_per_stored_leaf": payload_total / max(1, stored_leaves),
        "copies_per_vpl": stored_leaves / max(1, len(copies)),
        "per_field": per_field,
        "overlap": [{"blocks": k, "vpls": level_vpls[k], "bytes": round(level_bytes[k])} for k in sorted(level_vpls)],
    }


def report(r):
    print(f"{r['archive']}: format {r['format']}, {r['vpls']:,} VPLs, {r['light_blocks']} light blocks "
          f"({', '.join(f'{v} {k}' for k, v in r['layouts'].items())}), {r['light_block_bytes'] / 2**20:.2f} MiB")
    print(f"  {r['bytes_per_vpl']:.1f} B per VPL, {r['bytes_per_stored_leaf']:.1f} B per stored leaf, "
          f"{r['copies_per_vpl']:.2f} copies per VPL ({r['stored_leaves']:,} leaves stored)")
    print("  per field:")
    for name, b in r["per_field"].items():
        print(f"    {name:20s} {b / 2**20:9.2f} MiB  {b / max(1, r['vpls']):7.1f} B/VPL  "
              f"{100 * b / max(1, r['light_block_bytes']):5.1f} %")
    print("  per level of overlap (VPLs stored in k blocks):")
    for o in r["overlap"]:
        print(f"    k = {o['blocks']:3d}: {o['vpls']:9,} VPLs, {o['bytes'] / 2**20:9.2f} MiB "
              f"({100 * o['bytes'] / max(1, r['light_block_bytes']):5.1f} %)")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("archives", nargs="+")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    rs = [measure(p) for p in a.archives]
    if a.json:
        print(json.dumps(rs, indent=2))
    else:
        for r in rs:
            report(r)


if __name__ == "__main__":
    main()
