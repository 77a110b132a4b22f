#!/usr/bin/env python3
"""Latency of `GET /v1/jobs/{id}` while `ooc-shade serve` renders.

Preps the Cornell box, starts the daemon on a free loopback port, submits one render and has
--clients threads poll its status as fast as they can until the render ends or a bound is hit
(--max-requests in total, --max-seconds of wall time). Prints JSON: p50/p99/max status latency
in milliseconds over the requests answered while the job was running, and the render time.

    bench/serve_load_bench.py --bin build [--resolution 128x128 --vpls 5000 --clients 4]
"""
import argparse
import http.client
import json
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import threading
import time

HERE = os.path.dirname(os.path.abspath(__file__))


def percentile(values, p):
    if not values:
        return None
    s = sorted(values)
    k = min(len(s) - 1, max(0, int(round(p / 100.0 * (len(s) - 1)))))
    return s[k]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--bin", default=os.path.join(HERE, "..", "build"), help="folder with ooc-prep and ooc-shade")
    ap.add_argument("--resolution", default="128x128")
    ap.add_argument("--vpls", type=int, default=5000)
    ap.add_argument("--exact", action="store_true", help="render with --exact (slower: a longer window)")
    ap.add_argument("--clients", type=int, default=4)
    ap.add_argument("--max-requests", type=int, default=20000)
    ap.add_argument("--max-seconds", type=float, default=60.0)
    args = ap.parse_args()

    prep = os.path.join(args.bin, "ooc-prep")
    shade = os.path.join(args.bin, "ooc-shade")
    env = dict(os.environ, XDG_RUNTIME_DIR=os.environ.get("XDG_RUNTIME_DIR", "/tmp"))
    with tempfile.TemporaryDirectory(prefix="ooc-serve-bench-") as work:
        root = os.path.join(work, "root")
        os.mkdir(root)
        subprocess.run([prep, "build", os.path.join(HERE, "..", "examples", "cornell-box", "scene.obj"),
                        "-o", os.path.join(root, "cb.ooc"), "--eye", "0,0,3.9", "--target", "0,0,2.9",
                        "--up", "0,1,0", "--fov", "39.3077", "--fov-axis", "smaller",
                        "--resolution", args.resolution, "--vpls", str(args.vpls), "--bounces", "1"],
                       check=True, stderr=subprocess.DEVNULL, env=env)
        port_file = os.path.join(work, "port")
        log = open(os.path.join(work, "serve.log"), "w")
        daemon = subprocess.Popen([shade, "serve", "--root", root, "--listen", "127.0.0.1:0",
                                   "--port-file", port_file, "--on-term", "cancel"], stderr=log, env=env)
        try:
            deadline = time.time() + 20
            while not (os.path.exists(port_file) and open(port_file).read().strip()):
                if time.time() > deadline or daemon.poll() is not None:
                    sys.exit("serve did not start")
                time.sleep(0.02)
            port = int(open(port_file).read())

            conn = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
            job = {"archive": "cb.ooc", "exact": bool(args.exact)}
            conn.request("POST", "/v1/jobs", json.dumps(job), {"Content-Type": "application/json"})
            r = conn.getresponse()
            body = json.loads(r.read())
            if r.status != 202:
                sys.exit("submit failed: %s" % body)
            job_id = body["id"]
            t_submit = time.time()

            lock = threading.Lock()
            latencies = []
            states = {}
            stop = threading.Event()
            count = [0]

            def client():
                c = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
                while not stop.is_set():
                    with lock:
                        if count[0] >= args.max_requests:
                            stop.set()
                            break
                        count[0] += 1
                    t0 = time.perf_counter()
                    try:
                        c.request("GET", "/v1/jobs/" + job_id)
                        resp = c.getresponse()
                        data = resp.read()
                    except (http.client.HTTPException, OSError):
                        c.close()
                        c = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
                        continue
                    dt = (time.perf_counter() - t0) * 1000.0
                    state = json.loads(data).get("state")
                    with lock:
                        states[state] = states.get(state, 0) + 1
                        if state == "running":
                            latencies.append(dt)
                    if state in ("done", "failed", "cancelled"):
                        stop.set()
                c.close()

            threads = [threading.Thread(target=client) for _ in range(args.clients)]
            for t in threads:
                t.start()
            stop.wait(args.max_seconds)
            stop.set()
            for t in threads:
                t.join()
            elapsed = time.time() - t_submit

            conn = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
            conn.request("GET", "/v1/jobs/" + job_id)
            final = json.loads(conn.getresponse().read())
            result = {
                "resolution": args.resolution, "vpls": args.vpls, "exact": bool(args.exact),
                "clients": args.clients, "requests": count[0], "requests_while_running": len(latencies),
                "states_seen": states, "final_state": final.get("state"), "window_s": round(elapsed, 3),
                "status_latency_ms": {
                    "p50": percentile(latencies, 50), "p99": percentile(latencies, 99),
                    "max": max(latencies) if latencies else None,
                    "mean": statistics.fmean(latencies) if latencies else None,
                },
            }
            print(json.dumps(result, indent=2))
        finally:
            daemon.send_signal(signal.SIGTERM)
            try:
                daemon.wait(30)
            except subprocess.TimeoutExpired:
                daemon.kill()


if __name__ == "__main__":
    main()
