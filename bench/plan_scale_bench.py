#!/usr/bin/env python3
"""`ooc-shade plan` at scale, two builds side by side: for each archive, device budget and
strategy, the baseline's `plan` and this build's, one after the other in the same invocation
(alternating, so both see the same machine load), each under a time limit. Reports the search's
CPU and wall time (the whole `plan` process: graph build + search + the simulations of both
evictions), its peak RSS, the predicted bytes under MIN (summed over the sample windows) and
against the compulsory, what auto chose and which rule decided (docs/strategies.md, "auto").

  bench/plan_scale_bench.py --shade build/ooc-shade --base-shade /work/base-bin/4635a9b/ooc-shade \\
      --archive /work/tmp/mus/m.ooc --budgets 1971322,3MiB --strategies sweep,auto \\
      [--timeout 600] [--nice 19] [--json FILE] [--markdown FILE]

A run that passes the time limit is reported as "stopped" with the CPU and RSS it had reached.
CPU time is the steadier figure on a shared machine (wall time includes other sessions' load).
A benchmark, not a test.
"""
import argparse
import json
import os
import resource
import subprocess
import sys
import time


def measure(cmd, timeout, niceness):
    """Runs cmd; returns (rc, stdout, wall_s, cpu_s, peak_rss_bytes, stopped)."""
    t0 = time.time()
    with open(os.devnull, "wb") as devnull:
        p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=devnull,
                             preexec_fn=(lambda: os.nice(niceness)) if niceness else None)
    out = bytearray()
    stopped = False
    os.set_blocking(p.stdout.fileno(), False)
    while True:
        try:
            chunk = p.stdout.read()
            if chunk:
                out += chunk
        except BlockingIOError:
            pass
        pid, status, usage = os.wait4(p.pid, os.WNOHANG)
        if pid:
            break
        if time.time() - t0 > timeout and not stopped:
            p.kill()
            stopped = True
        time.sleep(0.2)
    rest = p.stdout.read()
    if rest:
        out += rest
    wall = time.time() - t0
    rc = os.waitstatus_to_exitcode(status)
    return rc, out.decode(errors="replace"), wall, usage.ru_utime + usage.ru_stime, usage.ru_maxrss * 1024, stopped


def summarise(text):
    """Predicted MIN bytes summed over the windows' records, the compulsory, chosen, rule."""
    try:
        record = json.loads(text)
    except ValueError:
        return None
    rows = record.get("strategies", [])
    if not rows:
        return None
    row = rows[0]
    auto = row.get("auto", {})
    return {
        "predicted_min": row["predicted_bytes"]["min"],
        "unique": record.get("unique_bytes"),
        "amplification": row["amplification"]["min"],
        "chosen": row.get("chosen"),
        "search_s": row.get("search_s"),
        "rule": auto.get("rule"),
        "candidates": auto.get("candidates"),
        "local_work": auto.get("local_work"),
        "vertices": record.get("graph", {}).get("vertices"),
        "windows": record.get("windows", {}).get("count"),
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--shade", required=True)
    ap.add_argument("--base-shade", required=True)
    ap.add_argument("--archive", required=True, action="append")
    ap.add_argument("--budgets", required=True, help="comma-separated device budgets")
    ap.add_argument("--strategies", default="sweep,auto")
    ap.add_argument("--timeout", type=float, default=600)
    ap.add_argument("--nice", type=int, default=19)
    ap.add_argument("--json")
    ap.add_argument("--markdown")
    args = ap.parse_args()
    os.environ.setdefault("XDG_RUNTIME_DIR", "/tmp")  # lavapipe's loader wants one
    results = []
    lines = ["| archive | budget | strategy | build | CPU s | wall s | peak RSS | chose | predicted (MIN) | / compulsory | rule |",
             "|---|---|---|---|---:|---:|---:|---|---:|---:|---|"]
    for archive in args.archive:
        for budget in args.budgets.split(","):
            for strategy in args.strategies.split(","):
                for label, shade in (("base", args.base_shade), ("this", args.shade)):
                    cmd = [shade, "plan", archive, "--device-budget", budget, "--strategies", strategy, "--json"]
                    rc, out, wall, cpu, rss, stopped = measure(cmd, args.timeout, args.nice)
                    s = summarise(out) if rc == 0 else None
                    r = {"archive": archive, "budget": budget, "strategy": strategy, "build": label, "rc": rc,
                         "stopped": stopped, "wall_s": wall, "cpu_s": cpu, "peak_rss": rss, "plan": s}
                    results.append(r)
                    if s:
                        rule = s["rule"] or ""
                        if s["candidates"]:
                            rule = f"{s['candidates']}; {rule} (local work {s['local_work']:,})"
                        row = (f"| {os.path.basename(archive)} | {budget} | {strategy} | {label} | {cpu:.1f} | {wall:.1f} | "
                               f"{rss / 2**30:.2f} GiB | {s['chosen']} | {s['predicted_min']:,} | {s['amplification']:.1f} | {rule} |")
                    else:
                        why = f"stopped at {args.timeout:.0f} s" if stopped else f"rc {rc}"
                        row = (f"| {os.path.basename(archive)} | {budget} | {strategy} | {label} | {cpu:.1f} | {wall:.1f} | "
                               f"{rss / 2**30:.2f} GiB | {why} | | | |")
                    lines.append(row)
                    print(row, flush=True)
    text = "\n".join(lines) + "\n"
    if args.markdown:
        with open(args.markdown, "w") as f:
            f.write(text)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(results, f, indent=1)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
