#!/usr/bin/env bash
# Third device call: the point-mass hot path with one leaf per vector component (lipmjax.vec)
# against the previous hot path (commit 52c9669, unpacked under _old/ for this call only) in
# the same call, kernel profiles, and the gpu_large sweep. Writes what comes back into $OUT.
# Before the call: mkdir -p _old && git archive 52c9669 lipmjax | tar -x -C _old (untracked,
# not ignored, so it travels with the working tree; delete it afterwards).
set -u
export PYTHONUNBUFFERED=1
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader | tee "$OUT/log.txt"
python3 -c "import jax, jaxlib; print('jax', jax.__version__, 'jaxlib', jaxlib.__version__, jax.devices())" | tee -a "$OUT/log.txt"
if [ -d _old/lipmjax ]; then
  echo "== previous hot path (52c9669)" | tee -a "$OUT/log.txt"
  PYTHONPATH=/tmp/site:$PWD/_old python3 benchmarks/bench_sweep.py --batches 1000000 --numpy-batches \
      --steps 400 --out "$OUT/bench_old.json" 2>&1 | grep -v '^{' | tee -a "$OUT/log.txt"
fi
echo "== this hot path" | tee -a "$OUT/log.txt"
python3 benchmarks/bench_sweep.py --batches 1000 10000 100000 1000000 4000000 --numpy-batches \
    --steps 400 --out "$OUT/bench_new.json" 2>&1 | grep -v '^{' | tee -a "$OUT/log.txt"
for m in previous proposed; do
  timeout 90 python3 benchmarks/profile_rollout.py --method $m --batch 1000000 --top 8 2>&1 | grep -v "^WARNING" | tee -a "$OUT/log.txt"
done
/usr/bin/time -v python3 -m lipmjax sweep sweeps/gpu_large.toml --out /tmp/gpu_large --no-progress > /tmp/gl.log 2> /tmp/gl.time
tail -8 /tmp/gl.log | tee -a "$OUT/log.txt"; grep -E "Maximum resident|Elapsed" /tmp/gl.time | tee -a "$OUT/log.txt"
python3 -m lipmjax sweep sweeps/default.toml --out /tmp/default --no-progress 2>&1 | tail -6 | tee -a "$OUT/log.txt"
cp /tmp/default/results.parquet "$OUT/default_gpu_results.parquet"
cp /tmp/gpu_large/manifest.json "$OUT/gpu_large_manifest.json"
cp /tmp/gpu_large/summary.csv "$OUT/gpu_large_summary.csv"
