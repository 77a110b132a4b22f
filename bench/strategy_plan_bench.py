#!/usr/bin/env python3
"""Predicted I/O of the graph traversal strategies on a scene too large to render many
times here: the Cornell box with a grid of Stanford bunnies (bench/make_bunny_box.py; 30 copies =
2.08 M triangles) and 1 M VPLs, prepped once, then `ooc-shade plan` at device budgets of 1/4, 1/8
and 1/16 of the graph's block bytes, with stored and with recomputed cuts.

`plan` builds the render's own travel graph and runs the render's own strategy searches and
buffer simulator, without shading; the simulator is exact (the tests check it against the
scheduler, and bench/strategy_bench.py against measured renders), so the I/O amplification it
prints is what a render would upload. Budget = the plan's reserve + f x the graph's block bytes
(`unique_bytes`), as in strategy_bench.py; "rejected" means the budget is below the largest
vertex or the path keeps too many states alive (exit 5).

  bench/strategy_plan_bench.py --build /work/build [--work /tmp/ooc-strategy-plan-bench]
      [--copies 30] [--vpls 1000000] [--resolution 128] [--prep-args "--min-split-samples 16"]
      [--markdown FILE] [--json FILE]

Needs the two built executables and ../shared/scenes/bunny-raw. A benchmark, not a test.
"""
import argparse
import json
import os
import shlex
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
CAMERA = ["--eye", "0,0,3.9", "--target", "0,0,2.9", "--up", "0,1,0", "--fov", "39.3077", "--fov-axis", "smaller"]
FRACTIONS = [("1/4", 4), ("1/8", 8), ("1/16", 16)]
STRATEGIES = ["naive1", "naive2", "mst", "local", "ant", "sweep", "random", "auto"]


def run(cmd, env):
    t0 = time.time()
    p = subprocess.run(cmd, capture_output=True, text=True, env=env)
    return p, time.time() - t0


def plan(shade, archive, budget, cut_state, env):
    p, wall = run([shade, "plan", archive, "--device-budget", str(budget), "--cut-state", cut_state,
                   "--strategies", "all", "--json"], env)
    if p.returncode != 0:
        lines = p.stderr.strip().splitlines()
        return {"rc": p.returncode, "error": lines[-1] if lines else ""}
    record = json.loads(p.stdout)
    record["rc"] = 0
    record["wall_s"] = wall
    return record


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--build", required=True, help="build directory with ooc-prep and ooc-shade")
    ap.add_argument("--work", default="/tmp/ooc-strategy-plan-bench")
    ap.add_argument("--copies", type=int, default=30)
    ap.add_argument("--vpls", type=int, default=1_000_000)
    ap.add_argument("--resolution", type=int, default=128)
    ap.add_argument("--prep-args", default="", help="more ooc-prep build flags, e.g. the split floors")
    ap.add_argument("--markdown", help="also write the table here")
    ap.add_argument("--json", help="also write the plan records here")
    a = ap.parse_args()
    env = dict(os.environ)
    env.setdefault("XDG_RUNTIME_DIR", "/tmp")
    prep, shade = os.path.join(a.build, "ooc-prep"), os.path.join(a.build, "ooc-shade")
    os.makedirs(a.work, exist_ok=True)
    scene_dir = os.path.join(a.work, "scene")
    p, _ = run([sys.executable, os.path.join(HERE, "make_bunny_box.py"), scene_dir, "--copies", str(a.copies)], env)
    if p.returncode != 0:
        sys.exit(f"make_bunny_box.py failed:\n{p.stderr}")
    archive = os.path.join(a.work, "scene.ooc")
    prep_cmd = [prep, "build", os.path.join(scene_dir, "scene.obj"), "-o", archive, *CAMERA,
                "--resolution", f"{a.resolution}x{a.resolution}", "--vpls", str(a.vpls), "--bounces", "1",
                *shlex.split(a.prep_args)]
    print("prep:", " ".join(prep_cmd), file=sys.stderr, flush=True)
    p, prep_s = run(prep_cmd, env)
    if p.returncode != 0:
        sys.exit(f"ooc-prep failed ({p.returncode}):\n{p.stderr}")
    # A budget far above the archive: the plan record gives the block bytes and the reserve.
    base = plan(shade, archive, 1 << 40, "stored", env)
    if base["rc"] != 0:
        sys.exit(f"plan failed: {base['error']}")
    unique, g = base["unique_bytes"], base["graph"]
    rows = []
    for label, f in FRACTIONS:
        for cut_state in ("stored", "recomputed"):
            # Each cut state has its own reserve (recomputed cuts hold a scratch in it).
            reserve = plan(shade, archive, 1 << 40, cut_state, env)["reserve_bytes"]
            budget = reserve + unique // f
            r = plan(shade, archive, budget, cut_state, env)
            rows.append({"budget": label, "budget_bytes": budget, "cut_state": cut_state, "record": r})
            print(f"{label} {cut_state}: " + ("rejected: " + r["error"] if r["rc"] else " ".join(
                f"{s['strategy']}={s['amplification']['min']}" for s in r["strategies"])), file=sys.stderr, flush=True)
    out = [f"Scene: {a.copies} bunnies in the Cornell box, {a.vpls} VPLs, {a.resolution}x{a.resolution}, "
           f"prep {' '.join(shlex.split(a.prep_args)) or '(defaults)'} ({prep_s:.0f} s); {g['submatrices']} submatrices, "
           f"{g['mesh_blocks']} mesh blocks, {g['light_blocks']} light blocks, {g['vertices']} vertices; block bytes "
           f"{unique / 2**20:.1f} MiB (light {g['light_bytes'] / 2**20:.1f}, mesh {g['mesh_bytes'] / 2**20:.1f}), stored "
           f"states {g['state_bytes'] / 2**20:.1f} MiB; predicted I/O amplification (MIN), search s in parentheses",
           "",
           "| budget | cuts | " + " | ".join(STRATEGIES) + " |",
           "|---|---|" + "---:|" * len(STRATEGIES)]
    for row in rows:
        r = row["record"]
        if r["rc"]:
            why = "budget below the largest vertex" if "largest vertex" in r["error"] else r["error"][:60]
            out.append(f"| {row['budget']} | {row['cut_state']} | rejected: {why} |" + " |" * (len(STRATEGIES) - 1))
            continue
        by = {s["strategy"]: s for s in r["strategies"]}
        best = min((s["amplification"]["min"] for s in r["strategies"] if s["amplification"]["min"]), default=None)
        cells = []
        for name in STRATEGIES:
            s = by.get(name)
            amp = s["amplification"]["min"] if s else None
            if amp is None:
                cells.append("rejected")
                continue
            text = f"{amp:.3f}"
            if name == "auto":
                text += f" ({s['chosen']})"
            elif amp == best:
                text = f"**{text}**"
            cells.append(f"{text} ({s['search_s']:.2f})")
        out.append(f"| {row['budget']} | {row['cut_state']} | " + " | ".join(cells) + " |")
    table = "\n".join(out) + "\n"
    print(table)
    if a.markdown:
        with open(a.markdown, "w") as fh:
            fh.write(table)
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(rows, fh, indent=1)


if __name__ == "__main__":
    main()
