#!/usr/bin/env bash
# cluster/slurm/ooc-slurm.sh against a stand-in sbatch that runs each job at once on this host
# (array tasks one by one with SLURM_ARRAY_TASK_ID, a dependent job after them): the merged
# frame of 3 array tasks equals the single render (relMSE <= 1e-6), and a job the stand-in
# cannot satisfy (afterok on a failed array) never merges.
#
#   slurm_script_test.sh OOC_PREP OOC_SHADE REPO
set -euo pipefail
prep=$1 shade=$2 repo=$3
work=$(mktemp -d /tmp/ooc-slurm-test-XXXXXX)
trap 'rm -rf "$work"' EXIT

# The stand-in: --array=1-N runs the script N times; --dependency=afterok:J runs it only when
# every task of J exited 0. Job ids count up from 100.
mkdir "$work/bin"
cat > "$work/bin/sbatch" <<'EOF'
#!/usr/bin/env bash
array="" dep="" log=/dev/null
while [[ $1 == -* ]]; do
  case $1 in
    --array=*) array=${1#--array=} ;;
    --dependency=*) dep=${1#--dependency=afterok:} ;;
    --output=*) log=${1#--output=} ;;
  esac
  shift
done
state=$(dirname "$0")/state
id=$(( $(cat "$state/next" 2>/dev/null || echo 100) )); echo $((id + 1)) > "$state/next"
if [[ -n $dep && -e $state/failed-$dep ]]; then echo "$id"; exit 0; fi
if [[ -n $array ]]; then
  for ((t = ${array%-*}; t <= ${array#*-}; t++)); do
    SLURM_ARRAY_TASK_ID=$t "$@" > "${log//%a/$t}" 2>&1 || touch "$state/failed-$id"
  done
else
  "$@" > "$log" 2>&1 || touch "$state/failed-$id"
fi
echo "$id"
EOF
chmod +x "$work/bin/sbatch"
mkdir "$work/bin/state"
export PATH="$work/bin:$PATH"

"$prep" build "$repo/examples/cornell-box/scene.obj" -o "$work/cb.ooc" --resolution 32x32 --vpls 3000 --bounces 1 \
  --eye 0,0,3.9 --target 0,0,2.9 --up 0,1,0 --fov 39.3077 --fov-axis smaller > "$work/prep.log" 2>&1
"$shade" render "$work/cb.ooc" -o "$work/single.exr" --aovs 2> "$work/single.log"

"$repo/cluster/slurm/ooc-slurm.sh" submit "$work/cb.ooc" -n 3 -o "$work/frame.exr" --ooc-shade "$shade" -- --aovs
relmse=$("$shade" compare "$work/frame.exr" "$work/single.exr" --json |
  python3 -c 'import json, sys; print(json.load(sys.stdin)["relmse"])')
python3 -c "import sys; sys.exit(0 if $relmse <= 1e-6 else 1)" || { echo "relmse $relmse > 1e-6"; exit 1; }
[[ -f $work/frame.stats.json ]] || { echo "no merged stats"; exit 1; }
echo "3 array tasks merged: relmse $relmse against the single render"

# A failing array (a budget no block fits: exit 5) leaves no merged frame.
"$repo/cluster/slurm/ooc-slurm.sh" submit "$work/cb.ooc" -n 2 -o "$work/never.exr" --ooc-shade "$shade" \
  -- --device-budget 1KiB
if [[ -e $work/never.exr ]]; then echo "merged a failed array"; exit 1; fi
grep -q "exit code 5\|resource\|budget" "$work/never.parts/shard-1.log" || { cat "$work/never.parts/shard-1.log"; exit 1; }
echo "a failed array is not merged"
