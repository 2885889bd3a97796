#!/usr/bin/env bash
# Device calls of the scale and tuning work, one GPU (output in $OUT):
#   bash benchmarks/gpu_session.sh scale   the default sweep's table (to compare with a CPU run),
#                                          gpu_large and huge end to end, cold then warm cache
#   bash benchmarks/gpu_session.sh tune    gradient speed (bench_grad) and a full tuning run
#   bash benchmarks/gpu_session.sh lite    scale in about 6 minutes (for little device time):
#                                          gpu_large cold + warm (and before, from .before/),
#                                          the default sweep, huge once
#   bash benchmarks/gpu_session.sh mini    gpu_large cold + warm and huge once (about 4 min)
# The packages that the device image (Python 3.12, JAX with CUDA) lacks travel as wheels in .whl/
# (git-ignored), fetched here with
#   pip download --no-deps --only-binary=:all: --python-version 3.12 --implementation cp \
#     --platform manylinux_2_28_x86_64 --platform manylinux_2_27_x86_64 \
#     --platform manylinux_2_17_x86_64 --platform manylinux2014_x86_64 --platform any -d .whl \
#     mujoco==4.2.0 mujoco-core==4.2.0 mujoco-mjx==4.2.0 glfw PyOpenGL trimesh \
#     pydantic==2.14.4 pydantic_core==2.50.5 annotated-types typing-inspection cma
# and installed there first (the call carries .whl):
#   python3 -m pip install -q --no-index --no-deps --target /tmp/site .whl/*.whl
#   export PYTHONPATH=/tmp/site:$PWD; bash benchmarks/gpu_session.sh lite
set -u
export PYTHONUNBUFFERED=1
L="$OUT/log_$1.txt"
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader | tee "$L"
python3 -c "import jax, jaxlib; print('jax', jax.__version__, 'jaxlib', jaxlib.__version__, jax.devices())" | tee -a "$L"
date -u | tee -a "$L"
if [ "$1" = mini ]; then
  timeout 100 python3 benchmarks/bench_e2e.py --cases gpu-large gpu-large --timeout 45 \
      --out "$OUT/e2e_gpu_large.json" 2>&1 | tail -20 | tee -a "$L"
  timeout 170 python3 benchmarks/bench_e2e.py --cases huge --timeout 160 \
      --out "$OUT/e2e_gpu_huge.json" 2>&1 | tail -20 | tee -a "$L"
elif [ "$1" = lite ]; then  # most wanted first: a run cut short by its limit keeps what finished
  timeout 100 python3 benchmarks/bench_e2e.py --cases gpu-large gpu-large --timeout 45 \
      --out "$OUT/e2e_gpu_large.json" 2>&1 | tail -20 | tee -a "$L"
  [ -d .before/lipmjax ] && timeout 110 python3 benchmarks/bench_e2e.py --repo .before \
      --cases gpu-large gpu-large --timeout 50 --out "$OUT/e2e_gpu_large_before.json" 2>&1 \
      | tail -20 | tee -a "$L"
  timeout 60 python3 -m lipmjax sweep sweeps/default.toml --out /tmp/default --no-progress 2>&1 | tail -4 | tee -a "$L"
  cp /tmp/default/results.parquet "$OUT/default_gpu_results.parquet"
  timeout 170 python3 benchmarks/bench_e2e.py --cases huge --timeout 160 \
      --out "$OUT/e2e_gpu_huge.json" 2>&1 | tail -20 | tee -a "$L"
elif [ "$1" = scale ]; then
  timeout 60 python3 -m lipmjax sweep sweeps/default.toml --out /tmp/default --no-progress 2>&1 | tail -4 | tee -a "$L"
  cp /tmp/default/results.parquet "$OUT/default_gpu_results.parquet"
  # before / after in one run where a checkout of the old code travels in .before/
  # (git archive 2f20d8c | tar -x -C .before; name .before in the call's carry)
  B=(); [ -d .before/lipmjax ] && B=(--repo .before)
  timeout 200 python3 benchmarks/bench_e2e.py "${B[@]}" --repo . --cases gpu-large gpu-large \
      --timeout 45 --out "$OUT/e2e_gpu_large.json" 2>&1 | tail -40 | tee -a "$L"
  timeout 330 python3 benchmarks/bench_e2e.py --cases huge huge --timeout 160 \
      --out "$OUT/e2e_gpu_huge.json" 2>&1 | tail -40 | tee -a "$L"
else
  timeout 200 python3 benchmarks/bench_grad.py --method proposed --batches 256 1024 4096 \
      --out "$OUT/grad_gpu_proposed.json" 2>&1 | tail -25 | tee -a "$L"
  timeout 150 python3 benchmarks/bench_grad.py --method previous --batches 256 1024 \
      --out "$OUT/grad_gpu_previous.json" 2>&1 | tail -25 | tee -a "$L"
  /usr/bin/time -v timeout 200 python3 -m lipmjax tune sweeps/tune_smoke.toml --out /tmp/ts \
      --no-progress > /tmp/ts.log 2> /tmp/ts.time
  tail -5 /tmp/ts.log | tee -a "$L"; grep -E "Maximum resident|Elapsed" /tmp/ts.time | tee -a "$L"
  cp /tmp/ts/tuned.json "$OUT/tune_smoke_gpu.json" 2>/dev/null
fi
