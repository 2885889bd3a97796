#!/usr/bin/env bash
# Point-mass GPU measurements in one device call (see BENCHMARKS.md). Expects the wheels of
# .whl/ installed on PYTHONPATH and writes what comes back into $OUT.
set -u
export PYTHONUNBUFFERED=1
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader | tee "$OUT/gpu.txt"
python3 -c "import jax, jaxlib; print('jax', jax.__version__, 'jaxlib', jaxlib.__version__, jax.devices())" | tee -a "$OUT/gpu.txt"
python3 benchmarks/bench_sweep.py --batches 1000 10000 100000 1000000 4000000 --numpy-batches ${NUMPY_BATCHES:-} \
    --steps 400 --out "$OUT/bench_gpu.json" 2>&1 | grep -v '^{' | tee -a "$OUT/gpu.txt"
for s in default gpu_large; do
  /usr/bin/time -v python3 -m lipmjax sweep sweeps/$s.toml --out /tmp/$s --no-progress > /tmp/$s.log 2> /tmp/$s.time
  tail -8 /tmp/$s.log | tee -a "$OUT/gpu.txt"; grep -E "Maximum resident|Elapsed" /tmp/$s.time | tee -a "$OUT/gpu.txt"
done
cp /tmp/default/results.parquet "$OUT/default_gpu_results.parquet"
cp /tmp/default/manifest.json "$OUT/default_gpu_manifest.json"
cp /tmp/gpu_large/manifest.json "$OUT/gpu_large_manifest.json"
cp /tmp/gpu_large/summary.csv "$OUT/gpu_large_summary.csv"
cp /tmp/gpu_large/map_magnitude_duration.png "$OUT/gpu_large_map.png"
