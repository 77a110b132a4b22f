#!/usr/bin/env python3
"""Benchmark of the graph traversal strategies (the paper's "Graph Traversal Strategies", and ours):
I/O amplification, search time and render time of `ooc-shade render --strategy S` for naive1,
naive2, mst, local, ant, sweep, the random baseline and auto, on three scenes at device budgets of
1/4, 1/8 and 1/16 of the block bytes.

Scenes (small resolutions, so the whole run takes minutes on 2 cores):
  cornell-box           ../shared/scenes/cornell-box (36 triangles, 20,000 VPLs): light blocks
                        dominate
  cornell-box-measured  ../shared/scenes/cornell-box-measured, its camera from case.json
  bunny-box             generated here: the Cornell box with the Stanford bunny (69,451
                        triangles, ../shared/scenes/bunny-raw/bunny.obj) scaled 5x standing on
                        the floor; mesh blocks of ~1k triangles, so mesh I/O matters
Each is prepped once (ooc-prep build, small chunks, a small prep --device-budget and, where prep
has them, --min-split-samples 1 --min-split-vpls 1, so the graph has thousands of vertices), then
rendered:
  * once in core (naive1, the device's own budget): every block is loaded exactly once, so its
    bytes_uploaded is the compulsory I/O ("unique") and its stats give the reserve and the graph's
    block bytes;
  * for each fraction f in 1/4, 1/8, 1/16 at --device-budget = reserve + f * (graph block bytes),
    with every strategy. naive2 and mst keep many submatrix states alive and are rejected up
    front at these budgets (exit 5): the table shows "rejected".
Per run: I/O amplification = bytes_uploaded / unique (measured), the simulator's prediction
predicted_bytes / unique_bytes (graph units), time_s.search and time_s.total. The renders use
the default --eviction min and --cut-state stored, plus one row per budget of auto with
--cut-state recomputed (states of occlusion bits only, the cut rebuilt at every vertex); the
table also gives the simulator's prediction for the same path
under the paper's LRU (io.predicted_bytes_by_eviction.lru: the simulator is exact, which the
tests check), so each row compares the two evictions without a second render.

  bench/strategy_bench.py --build /work/build [--work /tmp/ooc-strategy-bench]
      [--scenes cornell-box,cornell-box-measured,bunny-box] [--markdown FILE] [--png docs/strategies.png]
      [--json FILE] [--from-json FILE]

Needs matplotlib for the PNG (`pip install matplotlib`); without it only the table is written.
This is a benchmark, not a test.
"""
import argparse
import json
import os
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
SOURCE = os.path.dirname(HERE)
SCENES = os.path.join(SOURCE, "..", "shared", "scenes")
STRATEGIES = ["naive1", "naive2", "mst", "local", "ant", "sweep", "random", "auto"]
FRACTIONS = [("1/4", 0.25), ("1/8", 0.125), ("1/16", 0.0625)]
# One more row per budget: auto with --cut-state recomputed (states of occlusion bits only).
RECOMPUTED = "auto, recomputed cuts"

CORNELL_CAMERA = ["--eye", "0,0,3.9", "--target", "0,0,2.9", "--up", "0,1,0", "--fov", "39.3077",
                  "--fov-axis", "smaller"]
SCENE_SETUPS = {
    "cornell-box": {
        "input": os.path.join(SCENES, "cornell-box", "scene.obj"),
        "prep": CORNELL_CAMERA + ["--resolution", "48x48", "--vpls", "20000", "--bounces", "1",
                                  "--chunk-triangles", "2", "--chunk-vpls", "64", "--device-budget", "384KiB"],
    },
    "cornell-box-measured": {
        "input": os.path.join(SCENES, "cornell-box-measured", "scene.obj"),
        "prep": ["--eye", "278,273,-800", "--target", "278,273,-799", "--up", "0,1,0", "--fov", "39.3077",
                 "--fov-axis", "y", "--resolution", "48x48", "--vpls", "20000", "--bounces", "1",
                 "--chunk-triangles", "2", "--chunk-vpls", "64", "--device-budget", "384KiB"],
    },
    "bunny-box": {
        "input": None,  # generated
        "prep": CORNELL_CAMERA + ["--resolution", "48x48", "--vpls", "2000", "--bounces", "1",
                                  "--chunk-triangles", "1024", "--chunk-vpls", "64", "--device-budget", "2MiB",
                                  "--block-bytes", "512KiB"],
    },
}


def write_bunny_box(directory):
    """The Cornell box (walls, two boxes, light) plus the bunny, scaled 5x, on the floor at
    front left; materials from the Cornell box's scene.mtl (the bunny is 'white')."""
    cornell = os.path.join(SCENES, "cornell-box")
    lines = open(os.path.join(cornell, "scene.obj")).read().splitlines()
    base = sum(1 for line in lines if line.startswith("v "))
    vertices, faces = [], []
    for line in open(os.path.join(SCENES, "bunny-raw", "bunny.obj")):
        if line.startswith("v "):
            vertices.append(tuple(float(t) for t in line.split()[1:4]))
        elif line.startswith("f "):
            faces.append([int(t.split("/")[0]) for t in line.split()[1:]])
    xs, ys, zs = zip(*vertices)
    cx, cz, y0 = (min(xs) + max(xs)) / 2, (min(zs) + max(zs)) / 2, min(ys)
    scale = 5.0
    out = lines + ["o bunny", "usemtl white"]
    out += ["v %.6f %.6f %.6f" % ((x - cx) * scale - 0.45, (y - y0) * scale - 1.0, (z - cz) * scale + 0.35)
            for x, y, z in vertices]
    out += ["f " + " ".join(str(i + base) for i in f) for f in faces]
    path = os.path.join(directory, "scene.obj")
    with open(path, "w") as f:
        f.write("\n".join(out) + "\n")
    with open(os.path.join(cornell, "scene.mtl")) as src, open(os.path.join(directory, "scene.mtl"), "w") as dst:
        dst.write(src.read())
    return path


def run(cmd, env=None):
    t0 = time.time()
    p = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    return p.returncode, time.time() - t0, p.stderr


def render(build, archive, out_dir, name, strategy, budget, env, extra=()):
    exr = os.path.join(out_dir, name + ".exr")
    stats = os.path.join(out_dir, name + ".json")
    cmd = [os.path.join(build, "ooc-shade"), "render", archive, "-o", exr, "--stats", stats, "--strategy", strategy]
    cmd += list(extra)
    if budget:
        cmd += ["--device-budget", str(budget)]
    rc, wall, err = run(cmd, env)
    if rc != 0:
        return {"rc": rc, "error": err.strip().splitlines()[-1] if err.strip() else ""}
    with open(stats) as f:
        s = json.load(f)
    s["rc"] = 0
    s["wall_s"] = wall
    return s


def bench_scene(build, work, scene, env):
    setup = SCENE_SETUPS[scene]
    d = os.path.join(work, scene)
    os.makedirs(d, exist_ok=True)
    source = setup["input"] or write_bunny_box(d)
    archive = os.path.join(d, scene + ".ooc")
    prep = [os.path.join(build, "ooc-prep"), "build", source, "-o", archive] + setup["prep"]
    # The paper's PARTITIONMATRIX rule (split down to single samples and VPLs) where this prep has
    # the minimum-split options: many small submatrices, so the order matters.
    help_text = subprocess.run([os.path.join(build, "ooc-prep"), "build", "--help"], stdout=subprocess.PIPE,
                               stderr=subprocess.STDOUT, text=True).stdout
    if "--min-split-samples" in help_text:
        prep += ["--min-split-samples", "1", "--min-split-vpls", "1"]
    rc, prep_s, err = run(prep)
    if rc != 0:
        sys.exit(f"{scene}: ooc-prep build failed: {err}")
    ref = render(build, archive, d, "in-core", "naive1", 0, env)
    if ref["rc"] != 0:
        sys.exit(f"{scene}: in-core render failed: {ref['error']}")
    unique = ref["io"]["bytes_uploaded"]
    unique_graph = ref["io"]["unique_bytes"]
    reserve = ref["device"]["reserve_bytes"]
    rows = []
    print(f"{scene}: {ref['graph']['scheduled_vertices']} vertices, {ref['graph']['submatrices']} submatrices, "
          f"{ref['graph']['mesh_blocks']} mesh blocks; compulsory {unique} B uploaded "
          f"({unique_graph} B in graph units), reserve {reserve} B; prep {prep_s:.1f} s", file=sys.stderr)
    # Light blocks are shared by many submatrices and loaded once, so on small scenes a fraction
    # of the compulsory bytes can be below what one vertex with its submatrix state needs; such a
    # budget runs at that least budget instead (marked "min" in the table).
    min_budget = ref["device"].get("min_budget_bytes", 0)
    for label, fraction in FRACTIONS:
        budget = reserve + int(fraction * unique_graph)
        clamped = budget < min_budget
        budget = max(budget, min_budget)
        for strategy, extra in [(x, ()) for x in STRATEGIES] + [(RECOMPUTED, ("--cut-state", "recomputed"))]:
            name = "auto" if strategy == RECOMPUTED else strategy
            tag = f"{label.replace('/', '_')}-{strategy.replace(', ', '-').replace(' ', '-')}"
            s = render(build, archive, d, tag, name, budget, env, extra)
            row = {"scene": scene, "budget": label, "budget_bytes": budget, "clamped": clamped, "strategy": strategy,
                   "rc": s["rc"]}
            if s["rc"] == 0:
                row.update({
                    "chosen": s["strategy"],
                    "amplification": s["io"]["bytes_uploaded"] / unique,
                    "predicted": (s["io"]["predicted_bytes"] / unique_graph) if s["io"]["predicted_bytes"] is not None else None,
                    "eviction": s.get("eviction", "lru"),
                    "predicted_lru": (s["io"]["predicted_bytes_by_eviction"]["lru"] / unique_graph)
                    if s["io"].get("predicted_bytes_by_eviction", {}).get("lru") is not None else None,
                    "search_s": s["time_s"]["search"],
                    "render_s": s["time_s"]["total"],
                    "evictions": s["io"]["evictions"],
                })
            else:
                row["error"] = s["error"]
            rows.append(row)
            print(f"  {label:>5} {strategy:>7}: " + (f"x{row['amplification']:.3f} (predicted x{row['predicted']:.3f}), "
                  f"search {row['search_s']:.3f} s, render {row['render_s']:.1f} s" if s["rc"] == 0 else f"rc {s['rc']}"),
                  file=sys.stderr)
    return {"scene": scene, "vertices": ref["graph"]["scheduled_vertices"], "unique_bytes": unique,
            "graph_unique_bytes": unique_graph, "reserve_bytes": reserve, "rows": rows}


def markdown(results):
    out = ["| scene | budget | strategy | I/O amplification | predicted | same path, LRU | search s | render s |",
           "|---|---|---|---:|---:|---:|---:|---:|"]
    for r in results:
        for label, _ in FRACTIONS:
            rows = [x for x in r["rows"] if x["budget"] == label]
            ok = [x for x in rows if x["rc"] == 0 and x["strategy"] not in ("random", "auto", RECOMPUTED)]
            best = min((x["amplification"] for x in ok), default=None)
            for x in rows:
                name = x["strategy"] + (f" → {x['chosen']}" if x["strategy"] in ("auto", RECOMPUTED) and x["rc"] == 0 else "")
                if x["rc"] != 0:
                    err = x.get("error", "")
                    why = ("budget below the largest vertex" if "largest vertex" in err else
                           "too many live states" if "states alive" in err else f"exit {x['rc']}")
                    out.append(f"| {r['scene']} | {label}{' (min)' if x.get('clamped') else ''} | {name} | rejected: {why} | | | | |")
                    continue
                label_shown = label + (" (min)" if x.get("clamped") else "")
                amp = f"{x['amplification']:.3f}"
                if x["strategy"] not in ("random", "auto", RECOMPUTED) and best is not None and x["amplification"] <= best * 1.0005:
                    amp = f"**{amp}**"
                pred = f"{x['predicted']:.3f}" if x["predicted"] is not None else "—"
                lru = f"{x['predicted_lru']:.3f}" if x.get("predicted_lru") is not None else "—"
                out.append(f"| {r['scene']} | {label_shown} | {name} | {amp} | {pred} | {lru} | {x['search_s']:.3f} | "
                           f"{x['render_s']:.1f} |")
    return "\n".join(out) + "\n"


def chart(results, path):
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib missing (pip install matplotlib): no PNG", file=sys.stderr)
        return
    names = [s for s in STRATEGIES if s != "auto"]
    fig, axes = plt.subplots(1, len(results), figsize=(5 * len(results), 4), squeeze=False)
    width = 0.8 / len(names)
    for ax, r in zip(axes[0], results):
        for k, strategy in enumerate(names):
            xs, ys = [], []
            for b, (label, _) in enumerate(FRACTIONS):
                row = next(x for x in r["rows"] if x["budget"] == label and x["strategy"] == strategy)
                if row["rc"] == 0:
                    xs.append(b + (k - len(names) / 2 + 0.5) * width)
                    ys.append(row["amplification"])
            if xs:
                ax.bar(xs, ys, width, label=strategy, color=f"C{k}")
        ax.axhline(1.3, color="k", linestyle="--", linewidth=0.8)
        ax.set_yscale("log")
        ax.set_xticks(range(len(FRACTIONS)))
        ax.set_xticklabels([f"budget {label}" for label, _ in FRACTIONS])
        ax.set_title(f"{r['scene']} ({r['vertices']} vertices)")
        ax.set_ylabel("bytes uploaded / compulsory (log)")
    axes[0][0].legend(fontsize=8)
    fig.suptitle("I/O amplification by strategy (naive2, mst: rejected by the budget check; dashed: 1.3x)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    print(f"wrote {path}", file=sys.stderr)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--build", help="build directory with ooc-prep and ooc-shade (required unless --from-json)")
    ap.add_argument("--work", default="/tmp/ooc-strategy-bench")
    ap.add_argument("--scenes", default=",".join(SCENE_SETUPS))
    ap.add_argument("--markdown", help="also write the table here")
    ap.add_argument("--png", default=os.path.join(SOURCE, "docs", "strategies.png"))
    ap.add_argument("--json", help="also write the raw results here")
    ap.add_argument("--from-json", help="no runs: redraw the table and the PNG from a --json file")
    a = ap.parse_args()
    if a.from_json:
        with open(a.from_json) as f:
            results = json.load(f)
        table = markdown(results)
        print(table)
        if a.markdown:
            with open(a.markdown, "w") as f:
                f.write(table)
        if a.png:
            chart(results, a.png)
        return
    if not a.build:
        ap.error("--build is required")
    env = dict(os.environ)
    env.setdefault("XDG_RUNTIME_DIR", "/tmp")
    os.makedirs(a.work, exist_ok=True)
    t0 = time.time()
    results = [bench_scene(a.build, a.work, s, env) for s in a.scenes.split(",")]
    table = markdown(results)
    print(table)
    if a.markdown:
        with open(a.markdown, "w") as f:
            f.write(table)
    if a.json:
        with open(a.json, "w") as f:
            json.dump(results, f, indent=1)
    if a.png:
        chart(results, a.png)
    print(f"total {time.time() - t0:.0f} s", file=sys.stderr)


if __name__ == "__main__":
    main()
