#!/usr/bin/env bash
# GPU check, at most 8 minutes on one GPU: the CUDA tests, both benchmarks on the GPU, a 2-minute
# training run; writes results/gpu/*.json, each with the card's name. Run it whenever a GPU machine
# is at hand (see README), then commit results/gpu/.
set -euo pipefail
cd "$(dirname "$0")/.."
python3 -c "import torch, sys; sys.exit(0 if torch.cuda.is_available() else 1)" 2>/dev/null || {
  # the GPU machine needs a CUDA build of torch 2.13.0; the CPU wheel of scripts/setup.sh cannot see a GPU
  python3 -m pip install -q "torch==2.13.0" --index-url https://download.pytorch.org/whl/cu128 || true
}
python3 -c "import torch, sys; sys.exit(0 if torch.cuda.is_available() else 'gpu_check: torch sees no CUDA device')"
python3 -m pip install -q -e ".[test]" >/dev/null
out=results/gpu
mkdir -p "$out"
card=$(python3 -c "import torch; print(torch.cuda.get_device_name(0))")
echo "gpu_check on: $card"
timeout 120 python3 -m pytest -q tests/test_device.py -k cuda | tee "$out/cuda_tests.txt"
timeout 120 python3 benchmarks/train_step.py --device cuda --repeats 10 --no-compile > "$out/train_step.json"
timeout 150 python3 benchmarks/rollout_vs_fea.py --device cuda --sizes 4800 31000 --no-compile > "$out/rollout_vs_fea.json"
data=$(mktemp -d)
timeout 60 python3 -m sgunet generate deformable_plate --out "$data/d" --num 40 --workers 8 --seed 1 >/dev/null
timeout 130 python3 -m sgunet train sgunet_deformable_plate --data "$data/d" --out "$data/run" --steps 1500 \
  --device cuda train.batch_size=16 train.valid_every=500 train.valid_trajectories=4 >/dev/null
python3 - "$card" "$data/run/summary.json" > "$out/train_run.json" <<'PY'
import json, sys
s = json.load(open(sys.argv[2]))
print(json.dumps({"card": sys.argv[1], "steps": s["steps"], "wall_time_s": s["wall_time_s"],
                  "steps_per_s": s["steps"] / s["wall_time_s"], "best_valid_rmse": s["best_valid_rmse"]}, indent=2))
PY
# DDP on one GPU must train exactly like no DDP: same seed, same batches, same loss
for mode in plain ddp; do
  launch="python3 -m sgunet"
  [ "$mode" = ddp ] && launch="python3 -m torch.distributed.run --nproc-per-node 1 -m sgunet"
  timeout 60 $launch train sgunet_deformable_plate --data "$data/d" --out "$data/$mode" --steps 40 --seed 3 \
    --device cuda train.log_every=10 train.valid_every=1000 >/dev/null
done
python3 - "$card" "$data/plain/log.csv" "$data/ddp/log.csv" > "$out/ddp_one_gpu.json" <<'PY'
import csv, json, sys
loss = lambda p: [float(r["loss"]) for r in csv.DictReader(open(p)) if r["loss"]]
a, b = loss(sys.argv[2]), loss(sys.argv[3])
print(json.dumps({"card": sys.argv[1], "plain_loss": a, "ddp_loss": b,
                  "max_relative_difference": max(abs(x - y) / abs(x) for x, y in zip(a, b))}, indent=2))
PY
echo "gpu_check: results in $out"
