#!/usr/bin/env bash
# PPO (rsl-rl) on MuJoCo-Warp, GetUp-Sigmaban-v0, 4096 worlds: train for at most 10 min wall
# (preset `gpu`: time_limit_s=600, checked after each 24-step iteration), evaluate the final policy
# deterministically (100 episodes, CPU MuJoCo, fixed bank) and write the result JSON to $OUT.
#
#   OUT=/tmp/out benchmarks/ppo_gpu_run.sh        # needs getup-bench with mujoco-warp, warp-lang, rsl-rl-lib
#   OUT=/tmp/out2 benchmarks/ppo_gpu_run.sh --set init_std=0.2   # extra arguments go to `getup-bench run`
#
# Environment: OUT (default ./runs-gpu), SEEDS (default 0), PYTHON (default python3), DEVICE (default cuda).
set -euo pipefail
OUT=${OUT:-runs-gpu}
PYTHON=${PYTHON:-python3}
export MUJOCO_GL=${MUJOCO_GL:-egl}
mkdir -p "$OUT"
"$PYTHON" -c 'import torch, warp, mujoco_warp, rsl_rl; assert torch.cuda.is_available(), "no CUDA GPU"'
"$PYTHON" -m getup_bench run --agent ppo --preset gpu --backend warp --device "${DEVICE:-cuda}" \
  --task GetUp-Sigmaban-v0 --num-envs 4096 --seeds "${SEEDS:-0}" --out "$OUT/runs" --no-progress "$@" \
  2> >(tee "$OUT/ppo_gpu.log" >&2)
RUN_DIR=$(ls -d "$OUT"/runs/GetUp-Sigmaban-v0/ppo-gpu* | head -1)
cp "$RUN_DIR/result.json" "$OUT/result.json"
cp "$RUN_DIR/seed-${SEEDS:-0}/policy.onnx" "$OUT/policy.onnx" 2>/dev/null || true
echo "result: $OUT/result.json"
