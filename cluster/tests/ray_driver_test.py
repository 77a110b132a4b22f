#!/usr/bin/env python3
"""The Ray driver (cluster/ooc_ray) on a local Ray cluster of 2 worker slots, in one process (Ray
starts in seconds, not milliseconds): the Cornell box in 2 shards, a two-frame sequence (through
the object store), and a run that loses a worker mid-task, each equal to single renders
(relMSE <= 1e-6 by `ooc-shade compare`).

    ray_driver_test.py --ooc-shade PATH --ooc-prep PATH --source REPO

Exits 77 (CTest's SKIP_RETURN_CODE) where `import ray` fails: Ray is optional.
"""
import argparse
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
import unittest

ARGS = None
HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))

CAMERA = ["--eye", "0,0,3.9", "--target", "0,0,2.9", "--up", "0,1,0", "--fov", "39.3077", "--fov-axis", "smaller"]
SIDE_CAMERA = ["--eye", "1.2,0.3,3.6", "--target", "0,0,0", "--up", "0,1,0", "--fov", "45"]


def run(cmd):
    p = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    if p.returncode != 0:
        raise AssertionError(f"{' '.join(cmd)} exited {p.returncode}: {p.stderr.decode(errors='replace')[-2000:]}")
    return p.stdout


def prep(out, camera, *extra):
    scene = os.path.join(ARGS.source, "examples", "cornell-box", "scene.obj")
    run([ARGS.ooc_prep, "build", scene, "-o", out, "--resolution", "32x32", "--vpls", "3000", "--bounces", "1"]
        + camera + list(extra))


def render_single(archive, out, view="main", flags=()):
    run([ARGS.ooc_shade, "render", archive, "--view", view, "-o", out] + list(flags))


def relmse(test, ref):
    return json.loads(run([ARGS.ooc_shade, "compare", test, ref, "--json"]))["relmse"]


class RayDriver(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        import ray

        from ooc_ray import driver

        cls.ray, cls.driver = ray, driver
        cls.dir = tempfile.mkdtemp(prefix="ooc-ray-test-")
        cls.archive = os.path.join(cls.dir, "cb.ooc")
        prep(cls.archive, CAMERA)
        render_single(cls.archive, os.path.join(cls.dir, "single.exr"), flags=["--aovs"])
        ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False,
                 runtime_env={"py_modules": [os.path.join(os.path.dirname(HERE), "ooc_ray")]})

    @classmethod
    def tearDownClass(cls):
        cls.ray.shutdown()
        shutil.rmtree(cls.dir, ignore_errors=True)

    def options(self, **kw):
        return self.driver.Options(ooc_shade=ARGS.ooc_shade, **kw)

    def test_cornell_box_in_two_shards_is_the_single_render(self):
        frames = self.driver.frames_of([self.archive], None, os.path.join(self.dir, "two.exr"))
        report = self.driver.render(frames, self.options(shards=2, flags=["--aovs"]), log=lambda m: None)
        self.assertLessEqual(relmse(frames[0].output, os.path.join(self.dir, "single.exr")), 1e-6)
        (frame,) = report["frames"]
        self.assertEqual(len(frame["shards"]), 2)
        self.assertTrue(all(s["bytes_read"] > 0 and s["time_s"] > 0 for s in frame["shards"]))
        self.assertEqual(sum(n["tasks"] for n in report["nodes"].values()), 2)
        self.assertEqual(sum(n["bytes_read"] for n in report["nodes"].values()), frame["bytes_read"])
        with open(os.path.join(self.dir, "two.stats.json")) as f:
            self.assertEqual(len(json.load(f)["shards"]), 2)

    def test_two_frame_sequence_through_the_object_store(self):
        # A camera path: two views of one archive where `ooc-prep view` exists to add the second,
        # else the same two cameras as two archives of one view each.
        # (The flags of `ooc-prep view` are assumed to be build's camera flags and --view.)
        listing = subprocess.run([ARGS.ooc_prep, "--help"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT).stdout
        multi_view = re.search(rb"^\s+view\b", listing, re.MULTILINE) is not None
        if multi_view:
            run([ARGS.ooc_prep, "view", self.archive, "--view", "side"] + SIDE_CAMERA)
            archives, refs = [self.archive], [(self.archive, "main"), (self.archive, "side")]
        else:
            side = os.path.join(self.dir, "side.ooc")
            prep(side, SIDE_CAMERA)
            archives, refs = [self.archive, side], [(self.archive, "main"), (side, "main")]
        frames = self.driver.frames_of(archives, None, os.path.join(self.dir, "seq-{frame}.exr"))
        self.assertEqual([(f.archive, f.view) for f in frames], refs)
        report = self.driver.render(frames, self.options(shards=2, ship=True), log=lambda m: None)
        self.assertEqual([f["frame"] for f in report["frames"]], [0, 1])
        for k, (archive, view) in enumerate(refs):
            ref = os.path.join(self.dir, f"seq-ref-{k}.exr")
            render_single(archive, ref, view)
            self.assertLessEqual(relmse(frames[k].output, ref), 1e-6, f"frame {k}")
        self.assertGreater(relmse(frames[1].output, frames[0].output), 1e-3, "the frames are two cameras")

    def test_survives_a_worker_killed_mid_task(self):
        ref = os.path.join(self.dir, "exact.exr")
        render_single(self.archive, ref, flags=["--exact"])  # --exact: shards of a second or more
        killed = []

        def kill_one_worker():
            deadline = time.monotonic() + 60
            while not killed and time.monotonic() < deadline:
                for pid in os.listdir("/proc"):
                    if not pid.isdigit():
                        continue
                    try:
                        with open(f"/proc/{pid}/cmdline", "rb") as f:
                            cmd = f.read().split(b"\0")
                        with open(f"/proc/{pid}/status") as f:
                            ppid = int(next(l for l in f if l.startswith("PPid:")).split()[1])
                    except (OSError, StopIteration, ValueError):
                        continue
                    if b"render" in cmd and b"--shard" in cmd and self.archive.encode() in cmd:
                        os.kill(ppid, signal.SIGKILL)  # the Ray worker running this render
                        killed.append(ppid)
                        return
                time.sleep(0.02)

        killer = threading.Thread(target=kill_one_worker)
        killer.start()
        frames = self.driver.frames_of([self.archive], None, os.path.join(self.dir, "killed.exr"))
        self.driver.render(frames, self.options(shards=2, flags=["--exact"]), log=lambda m: None)
        killer.join()
        self.assertEqual(len(killed), 1, "no render was found to kill")
        self.assertLessEqual(relmse(frames[0].output, ref), 1e-6)

    def test_a_permanent_failure_names_the_shard(self):
        frames = self.driver.frames_of([self.archive], None, os.path.join(self.dir, "never.exr"))
        with self.assertRaises(self.driver.RunFailed) as e:
            self.driver.render(frames, self.options(shards=2, flags=["--device-budget", "1KiB"]), log=lambda m: None)
        self.assertIn("exited 5", str(e.exception))
        self.assertFalse(os.path.exists(frames[0].output))


def main():
    global ARGS
    p = argparse.ArgumentParser()
    p.add_argument("--ooc-shade", required=True)
    p.add_argument("--ooc-prep", required=True)
    p.add_argument("--source", required=True)
    ARGS, rest = p.parse_known_args()
    try:
        import ray  # noqa: F401
    except ImportError:
        print("ray is not installed (pip install ray): the Ray driver test is skipped")
        return 77
    result = unittest.main(argv=[sys.argv[0]] + rest, exit=False, verbosity=2).result
    return 0 if result.wasSuccessful() else 1


if __name__ == "__main__":
    sys.exit(main())
