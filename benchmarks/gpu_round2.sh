#!/usr/bin/env bash
# Second device call: point-mass throughput with the full outcome and scan unroll, the MJX
# rigid-body benchmark against MuJoCo C on the host's cores, and the MJX GPU sweep with its
# point-mass twin and the model-gap map. Writes what comes back into $OUT.
set -u
export PYTHONUNBUFFERED=1
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader | tee "$OUT/log.txt"
python3 benchmarks/bench_sweep.py --batches 1000000 4000000 --unroll 1 4 --numpy-batches \
    --steps 400 --out "$OUT/bench_pointmass.json" 2>&1 | grep -v '^{' | tee -a "$OUT/log.txt"
timeout 60 python3 benchmarks/profile_rollout.py --batch 1000000 2>&1 | grep -v "^WARNING" | tee -a "$OUT/log.txt"
timeout 220 python3 benchmarks/bench_mjx.py --batches 4096 32768 --steps 100 \
    --out "$OUT/bench_mjx.json" 2>&1 | grep -v -i warp | tail -15 | tee -a "$OUT/log.txt"
timeout 270 python3 -m lipmjax sweep sweeps/mjx_gpu.toml --out /tmp/mjx_gpu --no-progress 2>&1 | grep -v -i warp | tail -6 | tee -a "$OUT/log.txt"
python3 -m lipmjax sweep sweeps/mjx_gpu.toml --set sweep.backend=point_mass --out /tmp/mjx_gpu_pm --no-progress 2>&1 | tail -5 | tee -a "$OUT/log.txt"
python3 -m lipmjax gap /tmp/mjx_gpu_pm /tmp/mjx_gpu --out /tmp/gap 2>&1 | tee -a "$OUT/log.txt"
mkdir -p "$OUT/mjx"
cp /tmp/mjx_gpu/results.parquet /tmp/mjx_gpu/manifest.json "$OUT/mjx/" 2>/dev/null
cp /tmp/gap/gap_summary.json /tmp/gap/gap_duration_magnitude.png "$OUT/" 2>/dev/null
