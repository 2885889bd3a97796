"""End-to-end sweep benchmark: wall time and peak host RSS of whole ``lipmjax sweep`` runs.

Each case runs ``python -m lipmjax sweep CONFIG --out TMP --no-progress [--set ...]`` in a fresh
subprocess and reads that process's own peak RSS from ``os.wait4`` (``ru_maxrss`` of the child:
not a running maximum over earlier cases). ``--repo DIR`` runs the code of another checkout (its
folder first on ``PYTHONPATH``, as the cwd), so one command measures before and after:

    python benchmarks/bench_e2e.py --cases default-cold default-warm --repo /tmp/before \
        --repo . --out benchmarks/results/e2e_cpu.json

Cases: ``default-cold`` / ``default-warm`` (``sweeps/default.toml`` with an empty, then the same
filled, persistent compilation cache: ``JAX_COMPILATION_CACHE_DIR``), ``cells-cpu`` (the grid
of ``sweeps/huge.toml`` with 4 replicas and a 4 s horizon: 4,194,304 scenarios per method in
cells mode),
``gpu-large`` (``sweeps/gpu_large.toml``) and ``huge`` (``sweeps/huge.toml``); the cases of a
repo share one cache in the order given, so ``--cases gpu-large gpu-large`` measures a cold,
then a warm run. Prints JSON
with the device, versions, and per case the wall time, peak RSS, exit code and the manifest's
compile / run / report times.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

# case -> (config, --set overrides); the cases of one --repo share one compilation cache, in
# the order given (so "default-cold default-warm" is a cold, then a warm run)
CASES = {
    "default-cold": ("sweeps/default.toml", []),
    "default-warm": ("sweeps/default.toml", []),
    # 4,194,304 scenarios per method; a 4 s horizon (400 ticks) keeps it to minutes on 2 cores
    "cells-cpu": ("sweeps/huge.toml", ["sweep.replicas=4", "sweep.horizon=4.0"]),
    "gpu-large": ("sweeps/gpu_large.toml", []),
    "huge": ("sweeps/huge.toml", []),
}


def run_case(repo: Path, config: str, sets: list[str], cache: Path, work: Path,
             timeout: float) -> dict:
    out = work / "out"
    shutil.rmtree(out, ignore_errors=True)
    cmd = [sys.executable, "-m", "lipmjax", "sweep", config, "--out", str(out), "--no-progress"]
    for s in sets:
        cmd += ["--set", s]
    # the repo first, then whatever PYTHONPATH already holds (e.g. wheels unpacked elsewhere)
    path = os.pathsep.join(p for p in (str(repo), os.environ.get("PYTHONPATH", "")) if p)
    env = dict(os.environ, PYTHONPATH=path, JAX_COMPILATION_CACHE_DIR=str(cache))
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, cwd=repo, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT)
    deadline = t0 + timeout
    while True:
        pid, status, usage = os.wait4(proc.pid, os.WNOHANG)
        if pid:
            break
        if time.perf_counter() > deadline:
            proc.kill()
            pid, status, usage = os.wait4(proc.pid, 0)
            break
        time.sleep(0.05)
    wall = time.perf_counter() - t0
    log = proc.stdout.read().decode(errors="replace")
    rec = {"command": " ".join(cmd[1:]), "wall_s": wall, "rc": os.waitstatus_to_exitcode(status),
           # ru_maxrss is in KiB on Linux
           "peak_rss_bytes": usage.ru_maxrss * 1024, "log_tail": log[-1500:]}
    manifest = out / "manifest.json"
    if manifest.exists():
        m = json.loads(manifest.read_text())
        rec.update({k: m.get(k) for k in ("stage", "compile_s", "run_s", "report_s", "boundary_s",
                                          "scenarios_per_method", "rows", "chunk_size",
                                          "scenario_steps_per_s", "device_kind", "engine",
                                          "git_commit", "table")})
    return rec


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", nargs="+", default=["default-cold", "default-warm"],
                    choices=list(CASES))
    ap.add_argument("--repo", action="append", type=Path,
                    help="checkout whose code runs (repeat for before / after); default: .")
    ap.add_argument("--timeout", type=float, default=3600.0, help="[s] per case")
    ap.add_argument("--out", type=Path, help="write the JSON here too")
    args = ap.parse_args()
    repos = [r.resolve() for r in (args.repo or [Path(".")])]
    import jax  # the device and versions of this environment (the runs use the same one)

    dev = jax.devices()[0]
    result = {"date_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
              "host": platform.node(), "cpu_count": os.cpu_count(),
              "device": f"{dev.platform}: {dev.device_kind}", "python": platform.python_version(),
              "jax": jax.__version__, "runs": []}
    for repo in repos:
        with tempfile.TemporaryDirectory(prefix="lipmjax-e2e-") as tmp:
            work, cache = Path(tmp), Path(tmp) / "jax-cache"
            cache.mkdir()
            for case in args.cases:
                config, sets = CASES[case]
                rec = run_case(repo, config, sets, cache, work, args.timeout)
                rec.update(case=case, repo=str(repo))
                result["runs"].append(rec)
                print(f"{repo.name or repo} {case}: {rec['wall_s']:.1f} s wall, "
                      f"{rec['peak_rss_bytes'] / 1e9:.2f} GB peak RSS, rc {rec['rc']}",
                      file=sys.stderr)
    text = json.dumps(result, indent=1)
    print(text)
    if args.out:
        args.out.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
