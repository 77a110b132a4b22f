"""Frames and their shards as Ray tasks: each task runs `ooc-shade render --shard I/N` on a node,
the driver merges each frame's partial images with `ooc-shade merge` (docs/cluster.md).

A frame is one view of one archive (a camera path is the views of an archive's manifest). The
archive is read where it lies, on a file system every node mounts, or, with ship=True, put once
into Ray's object store and written to each node's temporary folder the first time a task there
needs it. Every task asks for one GPU where the cluster has GPUs, else for `cpus_per_task`
CPUs. A task whose worker dies (a node lost, a process killed) or whose render fails in a way
that may pass (an I/O error, a signal) runs again, up to `retries` times; a render refused for
its arguments, an unsupported feature or a resource limit fails the whole run at once, since it
would fail the same way anywhere.
"""
import ctypes
import hashlib
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field

import ray

from . import archive as archive_file

# ooc-shade's exit codes (README, "Exit codes") that another attempt cannot change.
PERMANENT_EXIT_CODES = {1: "bad arguments", 3: "unsupported feature", 5: "resource limit"}
# Render flags the driver sets itself.
DRIVER_FLAGS = ("-o", "--output", "--shard", "--view", "--stats", "--png")


@dataclass
class Frame:
    archive: str  # path, as the nodes see it (unless shipped)
    view: str
    output: str  # the merged EXR, on the driver


@dataclass
class Options:
    shards: int = 1
    ooc_shade: str = "ooc-shade"  # as the nodes and the driver find it
    flags: list = field(default_factory=list)  # more `render` flags for every shard
    ship: bool = False  # put the archive into the object store instead of reading a shared path
    parts_dir: str = None  # shared folder for the partial images (default: through the object store)
    retries: int = 3
    gpus_per_task: float = None  # None: 1 where the cluster has GPUs, else 0
    cpus_per_task: float = 1
    keep_parts: bool = False
    stats: bool = True  # write OUTPUT's stats beside it (OUT.stats.json)


class RunFailed(Exception):
    """A shard failed for good or a merge refused its parts; the message says which."""


def _die_with_parent():
    # PR_SET_PDEATHSIG: a render whose worker was killed stops too, instead of running on.
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)
    except OSError:
        pass


def _node_archive(files, key):
    """The shipped archive written once per node (atomically), keyed by its identity."""
    root = os.path.join(tempfile.gettempdir(), f"ooc_ray-{os.getuid()}", key)
    if not os.path.isdir(root):
        os.makedirs(os.path.dirname(root), exist_ok=True)
        tmp = tempfile.mkdtemp(prefix=key + ".tmp-", dir=os.path.dirname(root))
        for name, data in files:
            with open(os.path.join(tmp, name), "wb") as f:
                f.write(data)
        try:
            os.rename(tmp, root)
        except OSError:  # another task on this node got there first
            shutil.rmtree(tmp, ignore_errors=True)
    return os.path.join(root, files[0][0])


def _node():
    ctx = ray.get_runtime_context()
    return {"host": socket.gethostname(), "node_id": ctx.get_node_id(), "ip": ray.util.get_node_ip_address()}


def render_shard(task, files=None):
    """One shard of one frame on this node: the Ray task's body. Returns the partial image (its
    bytes, or its path in task['parts_dir']), the shard's stats record and where it ran; a
    permanent failure is returned as {'error': ...}, a passing one raised, so Ray retries it."""
    archive = task["archive"] if files is None else _node_archive(files, task["ship_key"])
    work = tempfile.mkdtemp(prefix="ooc_ray-shard-")
    try:
        part, stats = os.path.join(work, "part.exr"), os.path.join(work, "part.json")
        i, n = task["shard"], task["count"]
        cmd = [task["ooc_shade"], "render", archive, "--view", task["view"], "--shard", f"{i}/{n}", "-o", part,
               "--stats", stats] + list(task["flags"])
        start = time.monotonic()
        p = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, preexec_fn=_die_with_parent)
        wall = time.monotonic() - start
        node = _node()
        if p.returncode != 0:
            tail = p.stderr.decode(errors="replace").strip().splitlines()[-3:]
            message = (f"{node['host']}: ooc-shade render --view {task['view']} --shard {i}/{n} exited "
                       f"{p.returncode}: {' | '.join(tail)}")
            if p.returncode in PERMANENT_EXIT_CODES:
                return {"error": message, "frame": task["frame"], "shard": i}
            raise RuntimeError(message)
        with open(stats) as f:
            record = json.load(f)
        result = {"frame": task["frame"], "shard": i, "stats": record, "node": node, "wall_s": wall}
        if task.get("parts_dir"):
            dest = os.path.join(task["parts_dir"], f"{task['frame_name']}.shard-{i}-of-{n}.exr")
            shutil.move(part, dest)
            result["path"] = dest
        else:
            with open(part, "rb") as f:
                result["exr"] = f.read()
        return result
    finally:
        shutil.rmtree(work, ignore_errors=True)


def _ship(path, graph_files):
    """The archive and its views' graph files as (name, bytes), and a key naming their content
    (their headers hold their sizes and checksums)."""
    files, digest = [], hashlib.sha256()
    for p in [path] + sorted(set(graph_files)):
        with open(p, "rb") as f:
            data = f.read()
        files.append((os.path.basename(p), data))
        digest.update(data[:64])
    return files, digest.hexdigest()[:32]


def frames_of(archives, views, output):
    """The frames of `archives`: each archive's `views` (None: every view its manifest lists), in
    order. `output` names each frame's EXR with str.format fields {view}, {frame} (0, 1, ...)
    and {archive} (the file's stem); more than one frame needs one of them."""
    frames = []
    for path in archives:
        listed = [name for name, _ in archive_file.views(path)]
        chosen = views or listed
        for v in chosen:
            if v not in listed:
                raise RunFailed(f"{path}: no view '{v}' (the archive has: {', '.join(listed) or 'none'})")
            frames.append((path, v))
    names = set()
    out = []
    for k, (path, v) in enumerate(frames):
        stem = os.path.splitext(os.path.basename(path))[0]
        name = output.format(view=v, frame=k, archive=stem)
        if name in names:
            raise RunFailed(f"-o {output}: frames would share the output {name}; use {{view}}, {{frame}} or {{archive}}")
        names.add(name)
        out.append(Frame(path, v, name))
    return out


def _merge(ooc_shade, parts, output, with_stats):
    cmd = [ooc_shade, "merge"] + parts + ["-o", output, "--json"]
    if with_stats:
        cmd += ["--stats", os.path.splitext(output)[0] + ".stats.json"]
    p = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    if p.returncode != 0:
        raise RunFailed(f"ooc-shade merge for {output} exited {p.returncode}: {p.stderr.decode(errors='replace').strip()}")
    return json.loads(p.stdout)


def render(frames, options, log=lambda m: print(m, file=sys.stderr)):
    """Renders `frames` (frames_of) in options.shards shards each on the Ray cluster this process
    is connected to (ray.init), merges each frame and returns the report: per frame its output,
    wall time and shards (node, render time, bytes read, predicted time), and per node its
    tasks, seconds and bytes read. Raises RunFailed naming the shard or frame that failed."""
    if options.shards < 1:
        raise RunFailed("--shards must be at least 1")
    for flag in options.flags:
        if flag.split("=")[0] in DRIVER_FLAGS:
            raise RunFailed(f"render flag {flag}: the driver sets it for each shard")
    gpus = options.gpus_per_task
    if gpus is None:
        gpus = 1 if ray.cluster_resources().get("GPU", 0) > 0 else 0
    resources = {"num_gpus": gpus, "num_cpus": 0 if gpus else options.cpus_per_task}
    task_fn = ray.remote(render_shard).options(max_retries=options.retries, retry_exceptions=True, **resources)

    shipped = {}
    if options.ship:
        for path in {f.archive for f in frames}:
            graphs = [g for _, g in archive_file.views(path) if g]
            files, key = _ship(path, graphs)
            shipped[path] = (ray.put(files), key)

    start = time.monotonic()
    pending, parts_of, started = {}, {}, {}
    for k, frame in enumerate(frames):
        started[k] = time.monotonic()
        parts_of[k] = {}
        for i in range(1, options.shards + 1):
            task = {"archive": frame.archive, "view": frame.view, "shard": i, "count": options.shards,
                    "ooc_shade": options.ooc_shade, "flags": options.flags, "frame": k,
                    "frame_name": f"frame-{k}", "parts_dir": options.parts_dir}
            if frame.archive in shipped:
                ref, task["ship_key"] = shipped[frame.archive]
                pending[task_fn.remote(task, ref)] = (k, i)
            else:
                pending[task_fn.remote(task)] = (k, i)
    log(f"ooc_ray: {len(frames)} frame(s) x {options.shards} shard(s) = {len(pending)} tasks, "
        f"{'1 GPU' if gpus else f'{options.cpus_per_task:g} CPU'} each")

    report = {"shards": options.shards, "frames": [], "nodes": {}}
    work = tempfile.mkdtemp(prefix="ooc_ray-parts-")
    try:
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            k, i = pending.pop(done[0])
            try:
                result = ray.get(done[0])
            except ray.exceptions.RayError as e:
                for ref in pending:
                    ray.cancel(ref, force=True)
                raise RunFailed(f"frame {frames[k].view} of {frames[k].archive}, shard {i}/{options.shards}: "
                                f"failed after {options.retries} retries: {e}") from e
            if "error" in result:
                for ref in pending:
                    ray.cancel(ref, force=True)
                raise RunFailed(result["error"])
            if "exr" in result:
                path = os.path.join(work, f"frame-{k}.shard-{i}-of-{options.shards}.exr")
                with open(path, "wb") as f:
                    f.write(result.pop("exr"))
                result["path"] = path
            parts_of[k][i] = result
            log(f"ooc_ray: frame {k} shard {i}/{options.shards} done on {result['node']['host']} "
                f"in {result['wall_s']:.2f} s")
            if len(parts_of[k]) == options.shards:
                report["frames"].append(_finish_frame(frames[k], k, parts_of[k], started[k], options))
                log(f"ooc_ray: frame {k} merged into {frames[k].output}")
    finally:
        if not options.keep_parts:
            shutil.rmtree(work, ignore_errors=True)
    report["frames"].sort(key=lambda f: f["frame"])
    report["wall_s"] = time.monotonic() - start
    for f in report["frames"]:
        for s in f["shards"]:
            n = report["nodes"].setdefault(s["node_id"], {"host": s["host"], "ip": s["ip"], "tasks": 0,
                                                          "render_s": 0.0, "wall_s": 0.0, "bytes_read": 0})
            n["tasks"] += 1
            n["render_s"] += s["time_s"]
            n["wall_s"] += s["wall_s"]
            n["bytes_read"] += s["bytes_read"]
    return report


def _finish_frame(frame, k, parts, started, options):
    paths = [parts[i]["path"] for i in sorted(parts)]
    merged = _merge(options.ooc_shade, paths, frame.output, options.stats)
    if options.parts_dir and not options.keep_parts:
        for p in paths:
            os.remove(p)
    shards = []
    for i in sorted(parts):
        r = parts[i]
        shards.append({"index": i, "host": r["node"]["host"], "node_id": r["node"]["node_id"], "ip": r["node"]["ip"],
                       "time_s": r["stats"]["time_s"]["total"], "wall_s": r["wall_s"],
                       "bytes_read": r["stats"]["io"]["bytes_read"],
                       "submatrices": r["stats"].get("shard", {}).get("submatrices"),
                       "predicted_s": r["stats"].get("shard", {}).get("predicted", {}).get("predicted_s")})
    return {"frame": k, "archive": frame.archive, "view": frame.view, "output": frame.output,
            "wall_s": time.monotonic() - started, "node_seconds": merged["time_s"]["total"],
            "slowest_shard_s": merged["time_s"]["slowest_shard"], "bytes_read": merged["io"]["bytes_read"],
            "shards": shards}
