#!/usr/bin/env bash
# Every GPU check and benchmark of the project in one device call, results to $OUT (or ./gpu-out).
# Usage on the device machine, after staging the packages (../shared/device/README.md):
#   DEXHIER_GIT_REV=<rev> bash benchmarks/run_all_gpu.sh [quick]
# Each step runs even if an earlier one failed; the summary lists the exit codes.
set -u
out=${OUT:-gpu-out}; mkdir -p "$out"
export PYTHONUNBUFFERED=1 WANDB_MODE=${WANDB_MODE:-offline}
quick=${1:-}
declare -A rc
run() { local name=$1; shift; echo "== $name: $*"; "$@" > "$out/$name.log" 2>&1; rc[$name]=$?; tail -n 8 "$out/$name.log" | grep -v '^Module'; }
run gpu_tests python -m pytest -q -m gpu tests
run env_throughput python benchmarks/env_throughput.py --device cuda --out "$out"
run profile_env python benchmarks/profile_env.py --device cuda --worlds 16384 --out "$out"
run depth_throughput python benchmarks/depth_throughput.py --device cuda --out "$out"
if [ -z "$quick" ]; then
  run train_teacher python benchmarks/train_throughput.py --device cuda --num-worlds 16384 --stages teacher --out "$out/teacher"
  run train_planner python benchmarks/train_throughput.py --device cuda --num-worlds 4096 --minibatch 8192 --stages planner --depth --out "$out/planner"
fi
echo "== exit codes"; for k in "${!rc[@]}"; do echo "$k ${rc[$k]}"; done
