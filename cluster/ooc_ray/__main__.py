"""python3 -m ooc_ray render ARCHIVE... --shards N -o OUT.exr [options] [-- RENDER FLAGS]

Renders the frames of ARCHIVE (every view its manifest lists, or those --view names) on a Ray
cluster, each frame cut into N shards that run as Ray tasks, and merges each frame with
`ooc-shade merge`. Prints the run's report (per frame and per node: render seconds, wall
seconds, bytes read) as a table on stderr, or as JSON on stdout with --json. docs/cluster.md has
the set-up. Exit codes: 0 ok, 1 bad arguments, 2 a shard or merge failed (after its retries).
"""
import argparse
import json
import os
import sys

from . import driver
from .archive import ArchiveError


def _parser():
    p = argparse.ArgumentParser(prog="python3 -m ooc_ray", description=__doc__.split("\n\n")[1],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("render", help="render frames as shards on the cluster and merge them")
    r.add_argument("archives", nargs="+", metavar="ARCHIVE", help="archive(s), as the nodes see the path")
    r.add_argument("-o", "--output", required=True,
                   help="merged EXR per frame; with several frames a str.format pattern with {view}, {frame} "
                        "or {archive}, e.g. 'out/frame-{frame:04d}.exr'")
    r.add_argument("--shards", type=int, default=1, help="shards per frame (default 1)")
    r.add_argument("--view", action="append", help="a view to render (repeatable; default: every view)")
    r.add_argument("--address", default=None,
                   help="Ray cluster address (default: RAY_ADDRESS, else a local cluster for this run)")
    r.add_argument("--ooc-shade", default="ooc-shade", help="ooc-shade as the nodes and this host find it")
    r.add_argument("--ship", action="store_true",
                   help="send the archive through Ray's object store instead of reading it from a shared path")
    r.add_argument("--parts-dir", help="a shared folder for the partial images (default: the object store)")
    r.add_argument("--keep-parts", action="store_true", help="leave the partial images behind")
    r.add_argument("--retries", type=int, default=3, help="runs again of a failed or killed task (default 3)")
    r.add_argument("--gpus-per-task", type=float, help="default: 1 where the cluster has GPUs, else 0")
    r.add_argument("--cpus-per-task", type=float, default=1, help="CPUs per task without GPUs (default 1)")
    r.add_argument("--num-cpus", type=int, help="CPUs of the local cluster when no --address is given")
    r.add_argument("--json", action="store_true", help="print the report as JSON on stdout")
    r.epilog = "Flags after -- go to every `ooc-shade render` (e.g. -- --aovs --error 0.05)."
    return p


def _table(report):
    lines = [f"{'frame':<6} {'view':<12} {'wall s':>8} {'slowest s':>10} {'node s':>8} {'read':>12}  output"]
    for f in report["frames"]:
        lines.append(f"{f['frame']:<6} {f['view']:<12} {f['wall_s']:8.2f} {f['slowest_shard_s']:10.2f} "
                     f"{f['node_seconds']:8.2f} {f['bytes_read']:12d}  {f['output']}")
    lines.append(f"{'node':<24} {'tasks':>6} {'render s':>9} {'wall s':>8} {'read':>12}")
    for node_id, n in report["nodes"].items():
        lines.append(f"{n['host'] + ' ' + n['ip']:<24} {n['tasks']:6d} {n['render_s']:9.2f} {n['wall_s']:8.2f} "
                     f"{n['bytes_read']:12d}")
    lines.append(f"total wall {report['wall_s']:.2f} s")
    return "\n".join(lines)


def main(argv=None):
    argv = list(sys.argv[1:] if argv is None else argv)
    flags = argv[argv.index("--") + 1:] if "--" in argv else []
    args = _parser().parse_args(argv[:argv.index("--")] if "--" in argv else argv)
    try:
        frames = driver.frames_of(args.archives, args.view, args.output)
    except (ArchiveError, OSError) as e:
        print(f"ooc_ray: error: {e}", file=sys.stderr)
        return 2
    except (driver.RunFailed, KeyError, IndexError, ValueError) as e:
        print(f"ooc_ray: error: {e}", file=sys.stderr)
        return 1
    import ray

    init = {"address": args.address} if args.address else {"num_cpus": args.num_cpus}
    # The workers import this package from the copy Ray ships with the job.
    ray.init(runtime_env={"py_modules": [os.path.dirname(os.path.abspath(__file__))]}, log_to_driver=False, **init)
    options = driver.Options(shards=args.shards, ooc_shade=args.ooc_shade, flags=flags, ship=args.ship,
                             parts_dir=args.parts_dir, retries=args.retries, gpus_per_task=args.gpus_per_task,
                             cpus_per_task=args.cpus_per_task, keep_parts=args.keep_parts)
    try:
        report = driver.render(frames, options)
    except driver.RunFailed as e:
        print(f"ooc_ray: error: {e}", file=sys.stderr)
        return 2
    finally:
        ray.shutdown()
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        print(_table(report), file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
