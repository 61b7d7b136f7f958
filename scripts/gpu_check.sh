#!/usr/bin/env bash
# GPU check, at most 8 minutes on one GPU: the CUDA tests, both benchmarks on the GPU, a 2-minute
# training run (--precision auto: bf16 on cards that have it), DDP on one GPU against no DDP;
# writes gpu/*.json under $OUT (the device tool's folder that comes back) or results/, each with
# the card's name. Commit them as results/gpu/.
#
# The GPU machine needs nothing installed beyond its own PyTorch, NumPy, SciPy, h5py, PyYAML,
# matplotlib, tqdm and pytest: the code runs from src/, and what needs gmsh or our FEA was made by
# scripts/gpu_prepare.sh on a CPU machine (carry build/gpu_check).
# Dry run of the same steps on a CPU, small: GPU_CHECK_DEVICE=cpu bash scripts/gpu_check.sh
set -euo pipefail
cd "$(dirname "$0")/.."
export PYTHONPATH="$PWD/src${PYTHONPATH:+:$PYTHONPATH}" PYTHONUNBUFFERED=1
device=${GPU_CHECK_DEVICE:-cuda}
prep=build/gpu_check
for need in plates3d train_step/deformable_plate plate2d test_plates; do
  [ -e "$prep/$need" ] || { echo "gpu_check: $prep/$need is missing: run scripts/gpu_prepare.sh on a CPU machine, carry $prep"; exit 2; }
done
out="${OUT:-results}/gpu"
mkdir -p "$out"
if [ "$device" = cpu ]; then
  card="cpu (dry run)"; sizes="4800"; train_steps=20; repeats=2; limit=600; workers=1
  export OMP_NUM_THREADS=1  # a CPU shared with other jobs: more threads than free cores stall torch (DDP most)
else
  python3 -c "import torch, sys; sys.exit(0 if torch.cuda.is_available() else 'gpu_check: torch sees no CUDA device')"
  card=$(python3 -c "import torch; print(torch.cuda.get_device_name(0))"); sizes="4800 31000"; train_steps=1500; repeats=10; limit=150; workers=4
fi
echo "gpu_check on: $card (torch $(python3 -c 'import torch; print(torch.__version__)'))"
SGUNET_TEST_PLATES="$prep/test_plates" timeout $limit python3 -m pytest -q -p no:cacheprovider tests/test_device.py -k cuda \
  | tee "$out/cuda_tests.txt"
timeout $limit python3 benchmarks/train_step.py --device "$device" --repeats $repeats --no-compile \
  --cache "$prep/train_step" > "$out/train_step.json"
timeout $limit python3 benchmarks/rollout_vs_fea.py --device "$device" --sizes $sizes --no-compile \
  --cache "$prep/plates3d" > "$out/rollout_vs_fea.json"
runs=$(mktemp -d)
timeout $limit python3 -m sgunet train sgunet_deformable_plate --data "$prep/plate2d" --out "$runs/run" --steps $train_steps \
  --device "$device" --precision auto train.batch_size=16 train.valid_every=500 train.valid_trajectories=4 train.valid_batch=4 train.loader_workers=$workers >/dev/null
python3 - "$card" "$runs/run/summary.json" > "$out/train_run.json" <<'PY'
import json, sys
s = json.load(open(sys.argv[2]))
print(json.dumps({"card": sys.argv[1], "loader_workers": s["config"]["train"]["loader_workers"], "precision_ran": s["precision_ran"],
                  "steps": s["steps"], "wall_time_s": s["wall_time_s"],
                  "steps_per_s": s["steps"] / s["wall_time_s"], "best_valid_rmse": s["best_valid_rmse"]}, indent=2))
PY
# DDP on one device must train exactly like no DDP: same seed, same batches, same loss
for mode in plain ddp; do
  launch="python3 -m sgunet"
  [ "$mode" = ddp ] && launch="python3 -m torch.distributed.run --nproc-per-node 1 -m sgunet"
  timeout $limit $launch train sgunet_deformable_plate --data "$prep/plate2d" --out "$runs/$mode" --steps 40 --seed 3 \
    --device "$device" train.log_every=10 train.valid_every=1000 >/dev/null
done
python3 - "$card" "$runs/plain/log.csv" "$runs/ddp/log.csv" > "$out/ddp_one_gpu.json" <<'PY'
import csv, json, sys
loss = lambda p: [float(r["loss"]) for r in csv.DictReader(open(p)) if r["loss"]]
a, b = loss(sys.argv[2]), loss(sys.argv[3])
print(json.dumps({"card": sys.argv[1], "plain_loss": a, "ddp_loss": b,
                  "max_relative_difference": max(abs(x - y) / abs(x) for x, y in zip(a, b))}, indent=2))
PY
echo "gpu_check: results in $out"
