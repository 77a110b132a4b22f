#!/usr/bin/env python3
"""Scale without the cluster: the predicted speed-up of one frame on 1 to 64 nodes from the shard
cost model (`ooc-shade plan --shards`: the balance of the shards and the bytes each node must
read), beside measured frames on 1 and 2 local Ray workers in the same run (docs/cluster.md).

Scene: the Cornell box with the Stanford bunny (bench/make_bunny_box.py --copies 1, 69,487
triangles; ../shared/scenes/bunny-raw) at 48x48 with 5,000 VPLs and one bounce, prepped twice:
  coarse  prep --device-budget 2MiB --min-split-samples 32 --min-split-vpls 32 (about 1,000
          submatrices over 34 mesh blocks)
  fine    prep --device-budget 128KiB --min-split-samples 1 --min-split-vpls 1 (about 10,000
          smaller submatrices: how far the frame can be cut)
For each, `plan --shards 1,2,4,8,16,32,64` gives the partition; its speed-up is predicted twice,
with the built-in model and with a model fitted to a single render of the scene on this machine
(each kernel's device time over its invocations, the host's time per vertex, the fixed cost),
both over the very partition `render --shard` uses.

Measured (coarse scene, every render with LP_NUM_THREADS=1 so that a worker is one core): a
single `ooc-shade render`; the whole frame and its 2 shards each rendered alone, alternately
(what each of 2 dedicated nodes would do); then on one local Ray cluster of 2 CPUs, alternately, the frame as 1
shard on 1 worker (the task takes both CPUs, so one runs at a time) and as 2 shards on 2 workers,
each --repeat times after a warm-up run: every run's wall time (submit to merged EXR, as the
driver reports it), the best one's details, and the merged image's relMSE against the single
render. The machine is
shared and has 2 cores: the measured times carry that noise, the predictions do not.

  bench/cluster_bench.py --build BUILD [--work /tmp/ooc-cluster-bench] [--repeat 2]
      [--markdown FILE] [--json FILE]

Needs Ray (pip install ray) for the measured rows; without it only the predictions are made.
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
sys.path.insert(0, os.path.join(SOURCE, "cluster"))

CAMERA = ["--eye", "0,0,3.9", "--target", "0,0,2.9", "--up", "0,1,0", "--fov", "39.3077", "--fov-axis", "smaller"]
COMMON = ["--resolution", "48x48", "--vpls", "5000", "--bounces", "1", "--chunk-triangles", "2048",
          "--block-bytes", "512KiB"]
SCENES = {
    "coarse": ["--device-budget", "2MiB", "--min-split-samples", "32", "--min-split-vpls", "32"],
    "fine": ["--device-budget", "128KiB", "--min-split-samples", "1", "--min-split-vpls", "1"],
}
COUNTS = [1, 2, 4, 8, 16, 32, 64]
KERNELS = ["SAMPLELIGHTCUTS", "VISIBILITYTEST", "INTEGRATE"]
ENV = dict(os.environ, LP_NUM_THREADS="1", XDG_RUNTIME_DIR=os.environ.get("XDG_RUNTIME_DIR", "/tmp"))


def run(cmd, capture=True):
    p = subprocess.run(cmd, stdout=subprocess.PIPE if capture else subprocess.DEVNULL, stderr=subprocess.PIPE,
                       env=ENV)
    if p.returncode != 0:
        sys.exit(f"{' '.join(cmd)} exited {p.returncode}: {p.stderr.decode(errors='replace')[-2000:]}")
    return p.stdout


def prep(build, work, name):
    scene_dir = os.path.join(work, "bunny-box")
    if not os.path.exists(os.path.join(scene_dir, "scene.obj")):
        run([sys.executable, os.path.join(HERE, "make_bunny_box.py"), scene_dir, "--copies", "1"])
    archive = os.path.join(work, f"{name}.ooc")
    if not os.path.exists(archive):
        run([os.path.join(build, "ooc-prep"), "build", os.path.join(scene_dir, "scene.obj"), "-o", archive]
            + CAMERA + COMMON + SCENES[name])
    return archive


def fit_model(plan, stats):
    """The cost model fitted to one render: per-invocation kernel times, the host's time per vertex
    beyond the kernels, the fixed rest, and the read rate."""
    t, k = stats["time_s"], stats["time_s"]["kernels"] or {}
    inv = {n: plan["kernels"][n]["invocations"] for n in KERNELS}
    kernels = sum(k.get(n, 0) for n in KERNELS)
    vertices = stats["graph"]["scheduled_vertices"]
    busy = t.get("io_busy", 0)
    return {"lightcuts_s": k.get("SAMPLELIGHTCUTS", 0) / max(1, inv["SAMPLELIGHTCUTS"]),
            "visibility_s": k.get("VISIBILITYTEST", 0) / max(1, inv["VISIBILITYTEST"]),
            "integrate_s": k.get("INTEGRATE", 0) / max(1, inv["INTEGRATE"]),
            "vertex_s": max(0.0, t["compute"] - kernels) / max(1, vertices),
            "read_bytes_per_s": stats["io"]["bytes_read"] / busy if busy > 0 else 1e9,
            "fixed_s": max(0.0, t["total"] - t["compute"] - t["io_wait"])}


def predict(shard, m):
    inv = shard["invocations"]
    return (m["fixed_s"] + inv["SAMPLELIGHTCUTS"] * m["lightcuts_s"] + inv["VISIBILITYTEST"] * m["visibility_s"]
            + inv["INTEGRATE"] * m["integrate_s"] + shard["vertices"] * m["vertex_s"]
            + shard["read_bytes"] / m["read_bytes_per_s"])


def predictions(build, archive, fitted):
    plan = json.loads(run([os.path.join(build, "ooc-shade"), "plan", archive, "--strategies", "naive1", "--json",
                           "--shards", ",".join(map(str, COUNTS))]))
    rows = []
    one_fitted = None
    for c in plan["shards"]["counts"]:
        times = [predict(s, fitted) for s in c["shards"]] if fitted else []
        if c["count"] == 1 and times:
            one_fitted = times[0]
        rows.append({"count": c["count"], "speedup": c["speedup"], "balance": c["balance"],
                     "predicted_s": c["predicted_s"], "read_bytes": c["read_bytes"],
                     "max_node_read_bytes": c["max_node_read_bytes"],
                     "read_amplification": c["read_amplification"],
                     "fitted_s": max(times) if times else None,
                     "fitted_speedup": one_fitted / max(times) if times else None,
                     "nonempty": sum(1 for s in c["shards"] if s["submatrices"])})
    largest = max(s["predicted_s"] for s in plan["shards"]["counts"][-1]["shards"])
    return plan, rows, largest


def shards_alone(build, archive, repeat):
    """The whole frame and each of its 2 shards rendered alone, one after the other, alternately:
    what each of 2 dedicated nodes would do, free of the 2 local workers' contention for the
    machine's cores. Best total of each over `repeat` rounds."""
    shade = os.path.join(build, "ooc-shade")
    stats = os.path.join(os.path.dirname(archive), "alone.json")
    best = {}
    for _ in range(repeat):
        for shard in (None, "1/2", "2/2"):
            cmd = [shade, "render", archive, "-o", os.path.join(os.path.dirname(archive), "alone.exr"),
                   "--stats", stats] + (["--shard", shard] if shard else [])
            run(cmd)
            with open(stats) as f:
                s = json.load(f)
            key = shard or "whole"
            row = {"total_s": s["time_s"]["total"], "vertices": s["graph"]["scheduled_vertices"],
                   "predicted_s": s.get("shard", {}).get("predicted", {}).get("predicted_s")}
            if key not in best or row["total_s"] < best[key]["total_s"]:
                best[key] = row
    return best


def measure(build, archive, repeat, single_exr):
    try:
        import ray
    except ImportError:
        print("ray is not installed: no measured rows", file=sys.stderr)
        return None
    from ooc_ray import driver

    shade = os.path.join(build, "ooc-shade")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False,
             runtime_env={"py_modules": [os.path.join(SOURCE, "cluster", "ooc_ray")],
                          "env_vars": {"LP_NUM_THREADS": "1"}})
    work = os.path.dirname(archive)
    cases = {1: driver.Options(shards=1, ooc_shade=shade, cpus_per_task=2),
             2: driver.Options(shards=2, ooc_shade=shade, cpus_per_task=1)}
    best = {w: None for w in cases}
    runs = {w: [] for w in cases}
    try:
        for attempt in range(repeat + 1):  # the first is the warm-up
            for workers, options in cases.items():
                out = os.path.join(work, f"ray-{workers}.exr")
                frames = driver.frames_of([archive], None, out)
                report = driver.render(frames, options, log=lambda m: None)
                frame = report["frames"][0]
                print(f"  {workers} worker(s), run {attempt}: {frame['wall_s']:.2f} s wall, "
                      f"slowest shard {frame['slowest_shard_s']:.2f} s", file=sys.stderr)
                if attempt == 0:
                    continue
                rel = json.loads(run([shade, "compare", out, single_exr, "--json"]))["relmse"]
                row = {"workers": workers, "shards": options.shards, "wall_s": frame["wall_s"],
                       "slowest_shard_s": frame["slowest_shard_s"], "node_seconds": frame["node_seconds"],
                       "bytes_read": frame["bytes_read"], "relmse": rel,
                       "shard_times": [s["time_s"] for s in frame["shards"]],
                       "shard_predicted": [s["predicted_s"] for s in frame["shards"]]}
                runs[workers].append(row["wall_s"])
                if best[workers] is None or row["wall_s"] < best[workers]["wall_s"]:
                    best[workers] = row
    finally:
        ray.shutdown()
    for w in cases:
        best[w]["runs_wall_s"] = runs[w]
    return best


def markdown(result):
    out = []
    for name, s in result["scenes"].items():
        out.append(f"### {name}: {s['submatrices']} submatrices, {s['mesh_blocks']} mesh blocks, "
                   f"{s['light_blocks']} light blocks\n")
        out.append("| nodes | predicted s | speed-up | fitted s | fitted speed-up | balance | shards with work | "
                   "read, all nodes | read, most on a node | read amplification |")
        out.append("|---|---|---|---|---|---|---|---|---|---|")
        for r in s["rows"]:
            fitted = f"{r['fitted_s']:.2f}" if r["fitted_s"] else "-"
            fitted_up = f"{r['fitted_speedup']:.2f}x" if r["fitted_speedup"] else "-"
            out.append(f"| {r['count']} | {r['predicted_s']:.2f} | {r['speedup']:.2f}x | {fitted} | {fitted_up} | "
                       f"{r['balance']:.3f} | {r['nonempty']} | {r['read_bytes'] / 2**20:.1f} MiB | "
                       f"{r['max_node_read_bytes'] / 2**20:.2f} MiB | {r['read_amplification']:.2f}x |")
        out.append(f"\nSlowest of the 64 shards: {s['largest_shard_s']:.2f} s predicted (a submatrix is never split, so the largest one bounds every cut).\n")
    if result.get("fitted_model"):
        m = result["fitted_model"]
        out.append("Model fitted to the single render of the coarse scene: "
                   + ", ".join(f"{k} {v:.3g}" for k, v in m.items()) + ".\n")
    if result.get("alone"):
        a = result["alone"]
        slowest = max(a["1/2"]["total_s"], a["2/2"]["total_s"])
        out.append("Measured, coarse scene, each render alone (`ooc-shade render`, best of the rounds):\n")
        out.append("| render | total s | scheduled vertices | predicted s (built-in model) |")
        out.append("|---|---|---|---|")
        for k in ("whole", "1/2", "2/2"):
            pred = f"{a[k]['predicted_s']:.2f}" if a[k]["predicted_s"] else "-"
            out.append(f"| {'whole frame' if k == 'whole' else 'shard ' + k} | {a[k]['total_s']:.2f} | "
                       f"{a[k]['vertices']} | {pred} |")
        out.append(f"\nTwo dedicated nodes: the frame in {slowest:.2f} s (the slower shard), "
                   f"{a['whole']['total_s'] / slowest:.2f}x the whole frame's {a['whole']['total_s']:.2f} s.\n")
    if result.get("measured"):
        single = result["single_s"]
        out.append(f"Measured, coarse scene (single `ooc-shade render`: {single:.2f} s):\n")
        out.append("| Ray workers | shards | frame wall s (best) | every run's wall s, in order | slowest shard s | "
                   "node-seconds | bytes read | speed-up over 1 worker (best) | predicted (fitted) | relMSE vs single |")
        out.append("|---|---|---|---|---|---|---|---|---|---|")
        one = result["measured"]["1"]["wall_s"]
        fitted = {r["count"]: r["fitted_speedup"] for r in result["scenes"]["coarse"]["rows"]}
        for w in ("1", "2"):
            r = result["measured"][w]
            every = ", ".join(f"{x:.2f}" for x in r["runs_wall_s"])
            out.append(f"| {w} | {r['shards']} | {r['wall_s']:.2f} | {every} | {r['slowest_shard_s']:.2f} | "
                       f"{r['node_seconds']:.2f} | {r['bytes_read']} | {one / r['wall_s']:.2f}x | "
                       f"{(fitted.get(int(w)) or 0):.2f}x | {r['relmse']:.1e} |")
    return "\n".join(out) + "\n"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--build", required=True)
    ap.add_argument("--work", default="/tmp/ooc-cluster-bench")
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--markdown")
    ap.add_argument("--json")
    args = ap.parse_args()
    os.makedirs(args.work, exist_ok=True)
    shade = os.path.join(args.build, "ooc-shade")
    result = {"date": time.strftime("%Y-%m-%d"), "scenes": {}}

    coarse = prep(args.build, args.work, "coarse")
    single_exr = os.path.join(args.work, "single.exr")
    stats_file = os.path.join(args.work, "single.json")
    start = time.monotonic()
    run([shade, "render", coarse, "-o", single_exr, "--stats", stats_file])
    result["single_s"] = time.monotonic() - start
    with open(stats_file) as f:
        stats = json.load(f)
    plan = json.loads(run([shade, "plan", coarse, "--strategies", "naive1", "--json"]))
    fitted = fit_model(plan, stats)
    result["fitted_model"] = fitted
    for name in SCENES:
        archive = prep(args.build, args.work, name)
        plan, rows, largest = predictions(args.build, archive, fitted)
        g = plan["graph"]
        result["scenes"][name] = {"submatrices": g["submatrices"], "mesh_blocks": g["mesh_blocks"],
                                  "light_blocks": g["light_blocks"], "rows": rows, "largest_shard_s": largest,
                                  "model": plan["shards"]["model"]}
        print(f"{name}: predicted {rows[-1]['speedup']:.2f}x on 64 nodes", file=sys.stderr)
    result["alone"] = shards_alone(args.build, coarse, args.repeat)
    measured = measure(args.build, coarse, args.repeat, single_exr)
    if measured:
        result["measured"] = {str(k): v for k, v in measured.items()}
    text = markdown(result)
    print(text)
    if args.markdown:
        with open(args.markdown, "w") as f:
            f.write(text)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(result, f, indent=2)


if __name__ == "__main__":
    main()
