#!/usr/bin/env python3
"""An archive larger than RAM, rendered at a host budget (issue 19 part 3).

Renders one view of ARCHIVE with `ooc-shade render --host-budget` inside a memory cgroup whose
limit (process memory and page cache together, --memory-limit) is far below the archive's
size, so the kernel cannot keep the archive in its page cache: every block the host cache
misses is read from the disk, as on a machine with that much RAM. It prints what the issue asks
for, as one markdown table:

  - the archive's size against this machine's RAM and the cgroup's limit;
  - wall and CPU time, peak RSS (the stats' host.peak_rss_bytes) against the host budget;
  - bytes read from disk: the host cache's count (io.host_cache.bytes_from_disk) and the block
    device's (getrusage ru_inblock of the render, which counts only reads the page cache did
    not serve), against the view's compulsory bytes (every block once: io.unique_bytes) and
    `ooc-shade plan`'s prediction at the same budgets (--plan);
  - host cache hits, misses and evictions; bytes uploaded to the device;
  - the per-kernel device times and the time the kernels waited on I/O.

On lavapipe device memory is host memory, so the render's RSS holds the device budget too.

Usage (root, for the cgroup and --drop-caches):
  bench/over_ram_bench.py --shade build/ooc-shade ARCHIVE [--view NAME] --device-budget SIZE
      [--host-budget 4GiB] [--memory-limit 6GiB] [--strategy sweep] [--plan] [--drop-caches]
      [--work DIR] [--markdown FILE]

Make the archive with bench/make_museum.py and `ooc-prep build` (docs/bench-render.md, "An
archive larger than RAM" gives the commands of the measured run). Needs Python 3.
"""
import argparse
import json
import os
import re
import resource
import subprocess
import sys
import time

UNITS = {"": 1, "B": 1, "KiB": 1 << 10, "MiB": 1 << 20, "GiB": 1 << 30, "KB": 10**3, "MB": 10**6, "GB": 10**9}


def parse_size(text):
    m = re.fullmatch(r"\s*([0-9.]+)\s*([A-Za-z]*)\s*", text)
    if not m or m.group(2) not in UNITS:
        sys.exit(f"over_ram_bench: bad size {text!r} (e.g. 6GiB, 254000000)")
    return int(float(m.group(1)) * UNITS[m.group(2)])


def gib(n):
    return f"{n / (1 << 30):.2f} GiB"


def mem_total():
    with open("/proc/meminfo") as f:
        for line in f:
            if line.startswith("MemTotal:"):
                return int(line.split()[1]) * 1024
    return 0


class MemoryCgroup:
    """A memory cgroup of `limit` bytes (cgroup v2 or the v1 memory controller)."""

    def __init__(self, name, limit):
        v2 = "/sys/fs/cgroup/cgroup.controllers"
        if os.path.exists(v2) and "memory" in open(v2).read():
            self.path = f"/sys/fs/cgroup/{name}"
            self.limit_file, self.usage_file = "memory.max", "memory.peak"
        elif os.path.isdir("/sys/fs/cgroup/memory"):
            self.path = f"/sys/fs/cgroup/memory/{name}"
            self.limit_file, self.usage_file = "memory.limit_in_bytes", "memory.max_usage_in_bytes"
        else:
            sys.exit("over_ram_bench: no memory cgroup controller on this machine")
        os.makedirs(self.path, exist_ok=True)
        with open(os.path.join(self.path, self.limit_file), "w") as f:
            f.write(str(limit))

    def enter(self):  # in the child, before exec
        with open(os.path.join(self.path, "cgroup.procs"), "w") as f:
            f.write(str(os.getpid()))

    def peak(self):
        try:
            return int(open(os.path.join(self.path, self.usage_file)).read())
        except (OSError, ValueError):
            return None

    def remove(self):
        try:
            os.rmdir(self.path)
        except OSError:
            pass


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("archive")
    ap.add_argument("--shade", required=True, help="the ooc-shade binary")
    ap.add_argument("--view", default="main")
    ap.add_argument("--device-budget", required=True)
    ap.add_argument("--host-budget", default="4GiB")
    ap.add_argument("--memory-limit", default="6GiB", help="the cgroup's limit: process + page cache")
    ap.add_argument("--strategy", default="sweep")
    ap.add_argument("--plan", action="store_true", help="also predict the reads with `ooc-shade plan`")
    ap.add_argument("--drop-caches", action="store_true", help="empty the page cache first (root)")
    ap.add_argument("--work", default="/tmp/ooc-over-ram-bench")
    ap.add_argument("--timeout", type=float, default=None, help="stop the render after this many seconds")
    ap.add_argument("--markdown")
    a = ap.parse_args()

    os.makedirs(a.work, exist_ok=True)
    env = dict(os.environ, XDG_RUNTIME_DIR=os.environ.get("XDG_RUNTIME_DIR", "/tmp"))
    archive_bytes = os.path.getsize(a.archive)
    ram = mem_total()
    limit = parse_size(a.memory_limit)
    budgets = ["--device-budget", a.device_budget, "--host-budget", a.host_budget]

    predicted = None
    if a.plan:
        plan = subprocess.run([a.shade, "plan", a.archive, "--view", a.view, *budgets, "--strategies",
                               a.strategy, "--json"], capture_output=True, text=True, env=env)
        if plan.returncode != 0:
            sys.exit(f"over_ram_bench: plan failed ({plan.returncode}): {plan.stderr.strip()[-500:]}")
        predicted = json.loads(plan.stdout)["host_cache"]["bytes_from_disk"]

    if a.drop_caches:
        subprocess.run(["sync"], check=True)
        with open("/proc/sys/vm/drop_caches", "w") as f:
            f.write("3\n")

    stats_path = os.path.join(a.work, "stats.json")
    out = os.path.join(a.work, "render.exr")
    cg = MemoryCgroup(f"ooc-over-ram-{os.getpid()}", limit)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.monotonic()
    cmd = [a.shade, "render", a.archive, "--view", a.view, "-o", out, *budgets, "--strategy", a.strategy,
           "--stats", stats_path]
    print("over_ram_bench: " + " ".join(cmd), file=sys.stderr)
    try:
        proc = subprocess.run(cmd, env=env, preexec_fn=cg.enter, timeout=a.timeout,
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    except subprocess.TimeoutExpired:
        cg.remove()
        sys.exit(f"over_ram_bench: the render ran past --timeout {a.timeout} s")
    wall = time.monotonic() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cg_peak = cg.peak()
    cg.remove()
    if proc.returncode != 0:
        sys.exit(f"over_ram_bench: render failed ({proc.returncode}): {proc.stderr.strip()[-800:]}")
    s = json.load(open(stats_path))
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    device_reads = (after.ru_inblock - before.ru_inblock) * 512
    io, hc, host, k = s["io"], s["io"]["host_cache"], s["host"], s["time_s"]["kernels"]
    unique = io["unique_bytes"]
    peak_rss = host["peak_rss_bytes"]
    host_budget = host["budget_bytes"]

    rows = [
        ("archive", f"{archive_bytes / 1e9:.2f} GB ({gib(archive_bytes)}); RAM {gib(ram)}; cgroup limit "
                    f"{gib(limit)} (archive / limit {archive_bytes / limit:.1f}x)"),
        ("view, strategy", f"{a.view}, {s['strategy']}; {s['graph']['vertices']:,} vertices, "
                           f"{s['graph']['submatrices']:,} submatrices"),
        ("budgets", f"host {gib(host_budget)}, device {s['device']['budget_bytes'] / 2**20:.1f} MiB "
                    f"(view's blocks / {unique / s['device']['budget_bytes']:.1f})"),
        ("wall, CPU", f"{wall:.1f} s, {cpu:.1f} s"),
        ("peak RSS", f"{gib(peak_rss)} = host budget + {(peak_rss - host_budget) / 2**20:.0f} MiB; "
                     f"cgroup peak {gib(cg_peak) if cg_peak else '?'}"),
        ("read from disk (host cache)", f"{hc['bytes_from_disk'] / 1e9:.2f} GB = "
                                        f"{hc['bytes_from_disk'] / unique:.2f}x the compulsory "
                                        f"{unique / 1e9:.2f} GB" +
                                        (f"; plan predicted {predicted / 1e9:.2f} GB" if predicted is not None
                                         else "")),
        ("read by the block device", f"{device_reads / 1e9:.2f} GB (ru_inblock)"),
        ("host cache", f"{hc['hits']:,} hits, {hc['misses']:,} misses, {hc['evictions']:,} evictions, "
                       f"peak {gib(hc['peak_bytes'])}; prepare {hc['prepare_s']:.1f} s"),
        ("device", f"{io['block_loads']:,} loads, {io['bytes_uploaded'] / 1e9:.1f} GB uploaded "
                   f"({io['bytes_uploaded'] / unique:.1f}x), peak {s['device']['peak_bytes'] / 2**20:.1f} MiB"),
        ("kernels (device s)", ", ".join(f"{n} {v:.1f}" for n, v in k.items())),
        ("I/O", f"read+prepare busy {s['time_s']['io_busy']:.1f} s, kernels waited {s['time_s']['io_wait']:.1f} s"),
    ]
    lines = ["| | |", "|---|---|"] + [f"| {n} | {v} |" for n, v in rows]
    text = "\n".join(lines) + "\n"
    print(text)
    if a.markdown:
        with open(a.markdown, "w") as f:
            f.write(text)


if __name__ == "__main__":
    main()
