#!/usr/bin/env bash
# Run on a CPU machine with the project installed (scripts/setup.sh), before scripts/gpu_check.sh:
# everything the GPU check needs that takes gmsh or our FEA, which a GPU machine may lack. Writes
# build/gpu_check/ (about 20 MB): the 3D-plate FEA trajectories of the rollout benchmark (with the
# FEA's wall time on this machine, one thread), the training-step benchmark's samples, a 40-plate
# 2D data set for the training runs and the tests' small data set. Pass build/gpu_check in the
# device call's carry. Resumable: what exists is kept.
set -euo pipefail
cd "$(dirname "$0")/.."
prep=build/gpu_check
mkdir -p "$prep"
export OMP_NUM_THREADS=1
sizes=${GPU_CHECK_SIZES:-4800 31000}
python3 benchmarks/rollout_vs_fea.py --sizes $sizes --cache "$prep/plates3d" --prepare
python3 benchmarks/train_step.py --cache "$prep/train_step" --prepare
python3 -m sgunet generate deformable_plate --out "$prep/plate2d" --num 40 --seed 1 >/dev/null
[ -f "$prep/test_plates/meta.json" ] || python3 -c "import sys; sys.path.insert(0, 'tests'); from conftest import make_plate_data; make_plate_data('$prep/test_plates')"
du -sh "$prep"
