#!/usr/bin/env bash
# Device call to check a commit on one GPU: the engines agree, both engines' throughput at 1e6
# and 4e6 scenarios, and the default and gpu_large sweeps with engine auto. Output in $OUT.
set -u
export PYTHONUNBUFFERED=1
L="$OUT/log.txt"
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader | tee "$L"
python3 -c "import jax, jaxlib; print('jax', jax.__version__, 'jaxlib', jaxlib.__version__, jax.devices())" | tee -a "$L"
timeout 90 python3 benchmarks/check_engines.py --batch 100000 --steps 600 2>&1 | grep -v '^WARNING' | tee -a "$L"
timeout 150 python3 benchmarks/bench_sweep.py --engines triton xla --batches 1000000 4000000 \
    --numpy-batches --steps 400 --out "$OUT/bench.json" 2>&1 | grep -v '^{' | grep -v '^WARNING' | tee -a "$L"
/usr/bin/time -v timeout 110 python3 -m lipmjax sweep sweeps/gpu_large.toml --out /tmp/gpu_large --no-progress > /tmp/gl.log 2> /tmp/gl.time
tail -6 /tmp/gl.log | tee -a "$L"; grep -E "Maximum resident|Elapsed" /tmp/gl.time | tee -a "$L"
timeout 60 python3 -m lipmjax sweep sweeps/default.toml --out /tmp/default --no-progress 2>&1 | tail -5 | tee -a "$L"
cp /tmp/default/results.parquet "$OUT/default_gpu_results.parquet" 2>/dev/null
cp /tmp/gpu_large/manifest.json "$OUT/gpu_large_manifest.json" 2>/dev/null
