#!/usr/bin/env bash
# Stage everything a leased GPU machine (the `device` tool, ../shared/device/README.md) needs for
# benchmarks/ppo_gpu_run.sh, in git-ignored folders of this checkout:
#   .device/0 .device/1 .device/2   Warp, MuJoCo, MuJoCo-Warp and the wheels the GPU image lacks,
#                                   with rsl-rl-lib at the project's pin (prepare.sh takes the newest)
#   .bench/cache/banks              the tasks' training and evaluation banks (GETUP_BENCH_CACHE)
#   .bench/warp-aot-<robot>.tar.xz  CUDA kernel caches from benchmarks/warp_precompile.py
# Run from the project root (PYTHON: the project's venv python); 5.5 min on two cores with Warp's
# CPU kernels already cached.
#   benchmarks/stage_device.sh [TASK ...]      (default: GetUp-Wolfgang-v0 GetUp-Sigmaban-v0)
set -euo pipefail
PYTHON=${PYTHON:-.venv/bin/python}
PREPARE=${PREPARE:-../shared/device/prepare.sh}
ARCH=${ARCH:-90}  # H100 and H200
tasks=("$@")
[ ${#tasks[@]} -gt 0 ] || tasks=(GetUp-Wolfgang-v0 GetUp-Sigmaban-v0)
[ -x "$PREPARE" ] || { echo "no $PREPARE: set PREPARE to the device staging script" >&2; exit 2; }

# rsl-rl's logger imports GitPython, and getup_bench needs these; the GPU image has none of them.
rsl_pin=$(grep -o '"rsl-rl-lib[^"]*"' pyproject.toml | tr -d '"')
"$PREPARE" .device "$rsl_pin" array-api-compat tqdm jsonschema jsonschema-specifications referencing \
  rpds-py gitpython gitdb smmap
ls .device/2/wheels/rsl_rl_lib-*.whl

mkdir -p .bench
for task in "${tasks[@]}"; do
  GETUP_BENCH_CACHE=$PWD/.bench/cache "$PYTHON" -m getup_bench banks build "$task"
  robot=$(echo "$task" | sed -E 's/^GetUp-(.*)-v[0-9]+$/\1/' | tr '[:upper:]' '[:lower:]')
  cache=$(mktemp -d)
  "$PYTHON" benchmarks/warp_precompile.py "$task" --arch "$ARCH" --cache "$cache"
  # write beside, then rename: an interrupted run leaves the previous cache whole
  tar -cJf ".bench/warp-aot-$robot.tar.xz.tmp" -C "$cache" .
  mv ".bench/warp-aot-$robot.tar.xz.tmp" ".bench/warp-aot-$robot.tar.xz"
  rm -rf "$cache"
done
du -sh .device/* .bench
