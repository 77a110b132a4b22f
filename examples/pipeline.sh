#!/usr/bin/env bash
# The shading service from a shell pipeline (docs/serve.md): prep the Cornell box, start
# `ooc-shade serve` on a free loopback port, submit a job, poll it, fetch the image and the
# stats, and stop the daemon with SIGTERM. Runs in CI as the CTest `example.pipeline`.
#
#   examples/pipeline.sh [BIN_DIR [OUT.exr]]     BIN_DIR holds ooc-prep and ooc-shade (default build)
set -euo pipefail

here=$(cd "$(dirname "$0")" && pwd)
bin=${1:-$here/../build}
out=${2:-}
prep="$bin/ooc-prep"
shade="$bin/ooc-shade"
export XDG_RUNTIME_DIR=${XDG_RUNTIME_DIR:-/tmp}

work=$(mktemp -d)
pid=
cleanup() {
  if [[ -n $pid ]] && kill -0 "$pid" 2>/dev/null; then kill -KILL "$pid" 2>/dev/null || true; fi
  rm -rf "$work"
}
trap cleanup EXIT
mkdir "$work/root"

# 1. Prep: the archive lives under the daemon's --root.
"$prep" build "$here/cornell-box/scene.obj" -o "$work/root/cornell-box.ooc" \
  --eye 0,0,3.9 --target 0,0,2.9 --up 0,1,0 --fov 39.3077 --fov-axis smaller \
  --resolution "${RESOLUTION:-64x64}" --vpls "${VPLS:-2000}" --bounces 1 2> "$work/prep.log"

# 2. Serve on any free port; --port-file says which.
"$shade" serve --root "$work/root" --listen 127.0.0.1:0 --port-file "$work/port" 2> "$work/serve.log" &
pid=$!
for _ in $(seq 200); do [[ -s $work/port ]] && break; sleep 0.05; done
[[ -s $work/port ]] || { echo "pipeline: the daemon did not start" >&2; cat "$work/serve.log" >&2; exit 1; }
server="http://127.0.0.1:$(cat "$work/port")"

# 3. Submit (archive relative to --root) and poll.
id=$("$shade" submit --server "$server" --archive cornell-box.ooc --strategy naive1)
echo "pipeline: job $id on $server"
while :; do
  read -r state progress < <("$shade" status "$id" --server "$server")
  case $state in
    queued|running) sleep 0.2 ;;
    done) break ;;
    *) echo "pipeline: job $id $state" >&2; "$shade" status "$id" --server "$server" --json >&2; exit 1 ;;
  esac
done

# 4. Fetch the image and the stats.
"$shade" fetch "$id" --server "$server" -o "$work/image.exr" --stats "$work/stats.json"
[[ -s $work/image.exr ]] || { echo "pipeline: empty image" >&2; exit 1; }
grep -q '"strategy"' "$work/stats.json"
echo "pipeline: fetched $(stat -c %s "$work/image.exr") bytes of EXR, progress $progress"
if [[ -n $out ]]; then cp "$work/image.exr" "$out"; fi

# 5. Stop: SIGTERM finishes the running job (none now) and exits 0.
kill -TERM "$pid"
rc=0
wait "$pid" || rc=$?
pid=
[[ $rc -eq 0 ]] || { echo "pipeline: serve exited $rc" >&2; cat "$work/serve.log" >&2; exit 1; }
echo "pipeline: ok"
