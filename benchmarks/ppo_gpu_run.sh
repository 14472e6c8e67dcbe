#!/usr/bin/env bash
# PPO (rsl-rl) or fastsac on MuJoCo-Warp, 4096 worlds: train for at most 10 min wall (preset `gpu`:
# time_limit_s=600, checked after each 24-step iteration; GETUP_BENCH_TIME_LIMIT_S lowers it),
# evaluate the final policy deterministically (100 episodes, CPU MuJoCo, fixed bank) and copy the
# result, log and policy files flat into $OUT (the device tool returns flat, shallow folders).
#
#   OUT=/tmp/out benchmarks/ppo_gpu_run.sh        # needs getup-bench with mujoco-warp, warp-lang, rsl-rl-lib
#   OUT=/tmp/out2 NAME=ent TASK=GetUp-Wolfgang-v0 benchmarks/ppo_gpu_run.sh --set entropy_coef=0.01
#   OUT=/tmp/out3 NAME=fastsac AGENT=fastsac ENVS=1024 benchmarks/ppo_gpu_run.sh
#
# Environment: OUT (default ./runs-gpu), TASK (default GetUp-Sigmaban-v2), AGENT (ppo or fastsac),
# PRESET (default gpu), ENVS (worlds, default 4096), NAME (file prefix,
# default ppo), SEEDS (default 0), PYTHON (default python3), DEVICE (default cuda), RUNS (the
# run folder, default a new temporary one; name one to continue a run with `--extend --steps N`).
# Extra arguments go to `getup-bench run`. To skip the cold kernel compile on a fresh machine, set
# WARP_CACHE_PATH to a cache built beforehand by benchmarks/warp_precompile.py (no GPU needed).
# benchmarks/stage_device.sh stages the wheels, banks and kernel caches for the lent device machines.
set -euo pipefail
OUT=${OUT:-runs-gpu}
TASK=${TASK:-GetUp-Sigmaban-v2}
AGENT=${AGENT:-ppo}
PRESET=${PRESET:-gpu}
NAME=${NAME:-$AGENT}
SEED=${SEEDS:-0}
PYTHON=${PYTHON:-python3}
export MUJOCO_GL=${MUJOCO_GL:-egl}
mkdir -p "$OUT"
RUNS=${RUNS:-$(mktemp -d "${TMPDIR:-/tmp}/ppo-gpu-runs.XXXXXX")}
"$PYTHON" -c 'import torch, warp, mujoco_warp, rsl_rl; assert torch.cuda.is_available(), "no CUDA GPU"'
"$PYTHON" -m getup_bench run --agent "$AGENT" --preset "$PRESET" --backend warp --device "${DEVICE:-cuda}" \
  --task "$TASK" --num-envs "${ENVS:-4096}" --seeds "$SEED" --out "$RUNS" --no-progress "$@" \
  2> >(tee "$OUT/${NAME}_run.log" >&2)
RUN_DIR=$(ls -d "$RUNS/$TASK/$AGENT-$PRESET"* | head -1)
SEED_DIR="$RUN_DIR/seed-${SEED%%[-,]*}"
cp "$RUN_DIR/result.json" "$OUT/${NAME}_result.json"
for f in eval.json train.json policy.onnx policy.pt rsl_rl.log fastsac.pt; do
  cp "$SEED_DIR/$f" "$OUT/${NAME}_$f" 2>/dev/null || true
done
# rsl-rl's own iteration log (tensorboard events) for the learning curve
find "$SEED_DIR" -name 'events.out.tfevents*' -exec cp {} "$OUT/${NAME}_tb.events" \; -quit || true
echo "result: $OUT/${NAME}_result.json"
