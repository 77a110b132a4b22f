#!/usr/bin/env python3
"""Host-budget benchmark (issue 19 part 3): one archive rendered at one device budget and
several host budgets (`ooc-shade render --host-budget`), in the same invocation:

  - none: no --host-budget, every block load read from disk and prepared (shade before the
    host cache);
  - the least host budget the render accepts (its exit-5 message names it), then that plus
    1/8, 1/4, 1/2 and 1x of the archive's block bytes (--fractions), and a budget that holds
    every block (--all-factor x the block bytes).

For each: wall time, peak RSS (the stats' host.peak_rss_bytes, getrusage ru_maxrss), bytes read
from disk against the compulsory bytes (every block once: the all-blocks run's), host-cache
hits / misses / evictions, the cache's peak, plan's prediction of the bytes from disk at the same
budget (`ooc-shade plan --host-budget`), and the image's largest difference to the no-cache run
(`ooc-shade compare`; expected 0).

The scene: bench/make_bunny_box.py (Stanford bunnies in the Cornell box; --copies 30 = 2.08 M
triangles), prepped once at --resolution and --vpls (kept in --work and reused).

Usage:
  bench/host_budget_bench.py BUILD_DIR [--work DIR] [--copies N] [--vpls N] [--resolution N]
      [--device-fraction 8] [--fractions 8,4,2,1] [--strategy naive1] [--markdown FILE]

Needs Python 3 and the built BUILD_DIR/ooc-prep and BUILD_DIR/ooc-shade.
"""
import argparse
import json
import os
import platform
import re
import resource
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from render_budget_bench import CAMERA, mib, run  # noqa: E402  (the same scene camera and helpers)


def cpu_children():
    u = resource.getrusage(resource.RUSAGE_CHILDREN)
    return u.ru_utime + u.ru_stime


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("build_dir")
    ap.add_argument("--work", default="/tmp/ooc-host-budget-bench")
    ap.add_argument("--copies", type=int, default=30)
    ap.add_argument("--vpls", type=int, default=100_000)
    ap.add_argument("--resolution", type=int, default=128)
    ap.add_argument("--bounces", type=int, default=1)
    ap.add_argument("--prep-budget", default="512MiB")
    ap.add_argument("--device-fraction", type=float, default=8, help="device budget = block bytes / this")
    ap.add_argument("--fractions", default="8,4,2,1", help="host budgets: least + block bytes / F")
    ap.add_argument("--all-factor", type=float, default=4.0, help="the all-blocks run: least + this x block bytes")
    ap.add_argument("--strategy", default="naive1")
    ap.add_argument("--eviction", default="min")
    ap.add_argument("--markdown")
    a = ap.parse_args()

    prep = os.path.join(a.build_dir, "ooc-prep")
    shade = os.path.join(a.build_dir, "ooc-shade")
    for exe in (prep, shade):
        if not os.access(exe, os.X_OK):
            sys.exit(f"{exe}: not found")
    os.makedirs(a.work, exist_ok=True)
    env = dict(os.environ)
    env.setdefault("XDG_RUNTIME_DIR", "/tmp")
    scene_dir = os.path.join(a.work, f"scene_{a.copies}")
    scene = os.path.join(scene_dir, "scene.obj")
    archive = os.path.join(a.work, f"b{a.copies}_v{a.vpls}_r{a.resolution}_k{a.bounces}.ooc")
    if not os.path.exists(scene):
        p, s = run([sys.executable, os.path.join(HERE, "make_bunny_box.py"), scene_dir, "--copies", str(a.copies)])
        if p.returncode:
            sys.exit(p.stderr)
        print(p.stdout.strip(), f"({s:.1f} s)", flush=True)
    if not os.path.exists(archive):
        cmd = [prep, "build", scene, "-o", archive, *CAMERA, "--resolution", f"{a.resolution}x{a.resolution}",
               "--vpls", str(a.vpls), "--bounces", str(a.bounces), "--device-budget", a.prep_budget]
        print("prep:", " ".join(cmd), flush=True)
        p, s = run(cmd, env=env)
        if p.returncode:
            sys.exit(f"ooc-prep failed ({p.returncode}):\n{p.stderr}")
        print(f"  {s:.1f} s", flush=True)
    p, _ = run([prep, "inspect", archive, "--json"], env=env)
    if p.returncode:
        sys.exit(p.stderr)
    info = json.loads(p.stdout)
    kinds = info["chunks_by_kind"]
    block_bytes = kinds["light_block"]["payload_bytes"] + kinds["geometry"]["payload_bytes"]
    view = info["views"][0]
    device = int(block_bytes / a.device_fraction)
    common = ["--device-budget", str(device), "--eviction", a.eviction]

    # The least host budget: the exit-5 message of a budget far below it names it.
    p, _ = run([shade, "plan", archive, *common, "--host-budget", "1KiB", "--strategies", a.strategy, "--json"],
               env=env)
    m = re.search(r"at least [^(]*\((\d+) B\)", p.stderr)
    if p.returncode != 5 or not m:
        sys.exit(f"expected exit 5 naming the least host budget, got {p.returncode}: {p.stderr}")
    least = int(m.group(1))
    print(f"archive {archive}: {mib(info['archive_bytes'])}, block bytes {mib(block_bytes)}; device budget "
          f"{mib(device)}; least host budget {mib(least)}", flush=True)

    runs = [("none", None), ("least", least)]
    runs += [(f"least + 1/{f}", least + int(block_bytes / float(f))) for f in a.fractions.split(",")]
    runs += [("all blocks", least + int(a.all_factor * block_bytes))]
    runs += [("none (again)", None)]  # brackets the machine's drift over the runs
    results = []
    for name, budget in runs:
        out = os.path.join(a.work, f"run_{len(results)}.exr")
        stats_path = out + ".json"
        extra = [] if budget is None else ["--host-budget", str(budget)]
        predicted = None
        if budget is not None:
            pp, _ = run([shade, "plan", archive, *common, *extra, "--strategies", a.strategy, "--json"], env=env)
            if pp.returncode == 0:
                predicted = json.loads(pp.stdout).get("host_cache")
        cmd = [shade, "render", archive, "-o", out, "--stats", stats_path, *common, *extra, "--strategy", a.strategy]
        print(f"render {name} ({'-' if budget is None else mib(budget)}) ...", end=" ", flush=True)
        cpu0 = cpu_children()
        p, wall = run(cmd, env=env)
        cpu = cpu_children() - cpu0
        if p.returncode:
            sys.exit(f"exit {p.returncode}: {p.stderr}")
        with open(stats_path) as f:
            stats = json.load(f)
        results.append({"name": name, "budget": budget, "wall_s": wall, "cpu_s": cpu, "stats": stats, "image": out,
                        "predicted": predicted})
        print(f"{wall:.1f} s", flush=True)

    base = results[0]
    compulsory = results[-2]["stats"]["io"]["host_cache"]["bytes_from_disk"]
    for r in results[1:]:
        p, _ = run([shade, "compare", r["image"], base["image"], "--json"], env=env)
        r["compare"] = json.loads(p.stdout) if p.returncode == 0 else None
    head = ("| host budget | wall (s) | CPU (s) | CPU / none | read s | prepare s | peak RSS | read from disk "
            "| / compulsory | plan predicted | hits | misses | evictions | cache peak | max abs diff |")
    rows = [head, "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in results:
        s = r["stats"]
        h = s["io"]["host_cache"]
        pred = mib(r["predicted"]["bytes_from_disk"]) if r["predicted"] else "—"
        diff = "—" if r is base else (f"{r['compare']['max_abs']:.3g}" if r.get("compare") else "?")
        label = r["name"] if r["budget"] is None else f"{r['name']} = {mib(r['budget'])}"
        rows.append(f"| {label} | {r['wall_s']:.1f} | {r['cpu_s']:.1f} | {r['cpu_s'] / base['cpu_s']:.3f} | "
                    f"{s['time_s'].get('io_busy', 0):.2f} | {h.get('prepare_s', 0):.2f} | "
                    f"{mib(s['host']['peak_rss_bytes'])} | {mib(h['bytes_from_disk'])} | "
                    f"{h['bytes_from_disk'] / max(1, compulsory):.2f} | {pred} | {h['hits']} | {h['misses']} | "
                    f"{h['evictions']} | {mib(h['peak_bytes'])} | {diff} |")
    table = "\n".join(rows)
    fixed = base["stats"]["host"]
    setup = (f"Scene: {a.copies} bunnies in the Cornell box, {info['geometry']['triangles']:,} triangles, "
             f"{info['lights']['vpls']:,} VPLs, {a.resolution}x{a.resolution} ({view['samples']:,} samples); archive "
             f"{mib(info['archive_bytes'])}, block bytes {mib(block_bytes)}; device budget {mib(device)} (1/"
             f"{a.device_fraction:g}), {base['stats']['device']['windows']} sample window(s); strategy {a.strategy}, "
             f"eviction {a.eviction}; shade's fixed host bytes {mib(fixed['fixed_bytes'])}, largest vertex in flight "
             f"{mib(fixed['largest_vertex_bytes'])}; device peak {mib(base['stats']['device']['peak_bytes'])} (on lavapipe "
             f"device memory is host memory: in the RSS); device {base['stats'].get('device_name', '?')}; host "
             f"{platform.node()} ({os.cpu_count()} CPUs)")
    print()
    print(setup)
    print()
    print(table)
    if a.markdown:
        with open(a.markdown, "w") as f:
            f.write(setup + "\n\n" + table + "\n")
    with open(os.path.join(a.work, "results.json"), "w") as f:
        json.dump({"setup": setup, "runs": results}, f, indent=1)


if __name__ == "__main__":
    main()
