#!/usr/bin/env bash
# Fourth device call: the one-kernel rollout engine (lipmjax.backends.kernel, --engines triton) against
# the XLA engine on the same card, its block/warps knobs, the engines' label agreement on the
# GPU, and the gpu_large/default sweeps. Everything goes to $OUT/log.txt as it comes.
set -u
export PYTHONUNBUFFERED=1
L="$OUT/log.txt"
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader | tee "$L"
python3 -c "import jax, jaxlib; print('jax', jax.__version__, 'jaxlib', jaxlib.__version__, jax.devices())" | tee -a "$L"
b() { timeout "$1" python3 benchmarks/bench_sweep.py --numpy-batches --steps 400 "${@:2}" 2>&1 | grep -v '^{' | grep -v '^WARNING' | tee -a "$L"; }
echo "== check: engines agree on the GPU" | tee -a "$L"
timeout 90 python3 benchmarks/check_engines.py --batch 100000 --steps 600 2>&1 | grep -v '^WARNING' | tee -a "$L"
echo "== triton engine, default knobs" | tee -a "$L"
b 120 --engines triton --batches 1000 10000 100000 1000000 4000000 --out "$OUT/bench_triton.json"
echo "== xla engine (this hot path)" | tee -a "$L"
b 70 --engines xla --batches 1000000 4000000 --out "$OUT/bench_xla.json"
echo "== triton knobs at 1e6 (proposed)" | tee -a "$L"
b 90 --engines triton --methods proposed --batches 1000000 --blocks 64 128 256 --warps 2 4 --repeats 3 --out "$OUT/bench_knobs.json"
echo "== sweeps: engine auto (triton on CUDA), then default with xla" | tee -a "$L"
/usr/bin/time -v timeout 110 python3 -m lipmjax sweep sweeps/gpu_large.toml --out /tmp/gpu_large --no-progress > /tmp/gl.log 2> /tmp/gl.time
tail -8 /tmp/gl.log | tee -a "$L"; grep -E "Maximum resident|Elapsed" /tmp/gl.time | tee -a "$L"
timeout 50 python3 -m lipmjax sweep sweeps/default.toml --out /tmp/default --no-progress 2>&1 | tail -6 | tee -a "$L"
timeout 50 python3 -m lipmjax sweep sweeps/default.toml --out /tmp/default_xla --set sweep.engine=xla --no-progress 2>&1 | tail -3 | tee -a "$L"
cp /tmp/default_xla/results.parquet "$OUT/default_gpu_xla_results.parquet" 2>/dev/null
cp /tmp/default/results.parquet "$OUT/default_gpu_results.parquet" 2>/dev/null
cp /tmp/gpu_large/manifest.json "$OUT/gpu_large_manifest.json" 2>/dev/null
