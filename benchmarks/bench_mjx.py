"""Rigid-body (MJX) throughput: physics steps per second of jit(vmap(lipmjax.backends.mjx.rollout)) at
several batch sizes, trace and compile time apart from run time, and MuJoCo C stepping the same
scenarios on all CPU cores (``mujoco.rollout``) in the same run.

    python benchmarks/bench_mjx.py --batches 1024 4096 --steps 200 --out bench_mjx.json

Scenarios: random lateral pushes toward the swing foot (magnitude, duration, onset drawn with
``--seed``), the rest of Params at its defaults; method ``--method``. A physics step is one
``mjx.step`` (``MjxParams.substeps`` per 10 ms control tick); the MJX figure includes the
controller, the IK and the outcome stage that run once per tick.

MuJoCo C replays, open loop, the servo inputs and push forces that MJX computed for the same
scenarios (recorded from a pool of ``--c-pool`` scenarios, scenario i using pool[i % pool]):
the controller runs in JAX and a closed loop in C would be a Python loop per tick, so the C
figure is physics only, with ``--c-threads`` threads (default: all cores).

On JAX < 0.11 on CPU, vmapped MJX can deadlock at batch >= 384 (docs/mjx.md); this
script then sets ``--xla_cpu_enable_concurrency_optimized_scheduler=false`` before importing
JAX (about 25 % slower). On a GPU, ``XLA_FLAGS=--xla_gpu_triton_gemm_any=true`` may help.
Prints a markdown table; writes JSON (machine, versions, command, date) to ``--out``.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import json
import os
import platform
import sys
import time

import numpy as np


def scenarios(batch: int, seed: int):
    """Batched Params: random pushes toward the swing foot (the paper's experiment)."""
    import jax.numpy as jnp

    from lipmjax.core.params import Params, as_arrays

    rng = np.random.default_rng(seed)
    base = as_arrays(Params())
    push = base.push.replace(
        magnitude=jnp.asarray(rng.uniform(0.0, 40.0, batch), jnp.float32),
        duration=jnp.asarray(rng.uniform(0.02, 0.3, batch), jnp.float32),
        onset=jnp.asarray(rng.uniform(0.5, 1.5, batch), jnp.float32),
        direction=jnp.full(batch, 90.0, jnp.float32),
        toward_swing=jnp.ones(batch, bool),
    )
    return base, base.replace(push=push)


def _axes(base, params):
    import jax

    return jax.tree_util.tree_map(lambda _: None, base).replace(
        push=jax.tree_util.tree_map(lambda _: 0, params.push))


def mjx_params(limits: bool):
    """Default MjxParams, or with mighty's limits on (joint ranges, effort limits, leg check)."""
    from lipmjax.backends import mjx as mb
    from lipmjax.core.params import as_arrays

    return as_arrays(mb.MjxParams().with_limits() if limits else mb.MjxParams())


def bench_mjx(method: str, batch: int, steps: int, repeats: int, seed: int,
              limits: bool = False) -> dict:
    import jax

    from lipmjax.backends import mjx as mb
    from lipmjax.core.controller import Method

    mparams = mjx_params(limits)
    base, params = scenarios(batch, seed)

    def one(prm):
        out = mb.rollout(prm, Method[method.upper()], steps, False, mparams)[1]
        return out.fell, out.steps, out.criterion

    fn = jax.jit(jax.vmap(one, in_axes=(_axes(base, params),)))
    t0 = time.perf_counter()
    lowered = fn.lower(params)
    trace_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    compiled = lowered.compile()
    compile_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    fell, n_steps, _ = jax.block_until_ready(compiled(params))  # first run (warm-up)
    first_s = time.perf_counter() - t0
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(compiled(params))
        times.append(time.perf_counter() - t0)
    run_s = float(np.median(times))
    physics_steps = batch * steps * mparams.substeps
    return {"impl": "mjx", "method": method, "batch": batch, "ticks": steps, "limits": limits,
            "substeps": mparams.substeps, "trace_s": trace_s, "compile_s": compile_s,
            "first_run_s": first_s, "run_s": run_s, "run_s_all": times,
            "physics_steps_per_s": physics_steps / run_s,
            "scenario_ticks_per_s": batch * steps / run_s,
            "fell_fraction": float(np.mean(np.asarray(fell))),
            "mean_steps": float(np.mean(np.asarray(n_steps))),
            "device": str(jax.devices()[0])}


def open_loop_controls(mc, ctrl, force, qpos0, qvel0):
    """MuJoCo C ``mujoco.rollout`` inputs that replay MJX traces open loop.

    ``ctrl``: (pool, ticks, substeps, nu) servo inputs (``MjxTrace.ctrl``); ``force``: (pool,
    ticks, 2) [N] the push on the torso's COM (``MjxTrace.base.force``: a :class:`Vec2` or its
    ``.array()``); ``qpos0`` / ``qvel0`` the physics state at the start (``MjxTrace.qpos[0]``).
    Returns (initial state (nstate,) with the spec mjSTATE_FULLPHYSICS, control vectors (pool,
    ticks * substeps, nu + 6 nbody) with the spec mjSTATE_CTRL | mjSTATE_XFRC_APPLIED), float64.
    """
    import mujoco

    from lipmjax.backends import mjx as mb
    from lipmjax.core.vec import Vec2

    if isinstance(force, Vec2):  # the traces hold one leaf per component (lipmjax/core/vec.py)
        force = force.array()
    ctrl, force = np.asarray(ctrl, np.float64), np.asarray(force, np.float64)
    pool, steps, s, _ = ctrl.shape
    xfrc = np.zeros((pool, steps, s, mc.nbody, 6))
    xfrc[:, :, :, mb.geometry().torso, :2] = force[:, :, None, :]
    control = np.concatenate([ctrl, xfrc.reshape(pool, steps, s, -1)], -1)
    dc = mujoco.MjData(mc)
    dc.qpos[:], dc.qvel[:] = np.asarray(qpos0, np.float64), np.asarray(qvel0, np.float64)
    dc.ctrl[:] = dc.qpos[7:]  # the servo references of a start: the joint angles
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    initial = np.zeros(mujoco.mj_stateSize(mc, spec))
    mujoco.mj_getState(mc, dc, initial, spec)
    return initial, control.reshape(pool, steps * s, -1)


def record_controls(method: str, pool: int, steps: int, seed: int, limits: bool = False):
    """Servo inputs and push forces of ``pool`` MJX scenarios, as MuJoCo C control vectors
    (:func:`open_loop_controls`), and the initial physics state (every scenario starts from
    :func:`lipmjax.backends.mjx.init`'s, which pushes do not change: the first tick's record)."""
    import jax

    from lipmjax.backends import mjx as mb
    from lipmjax.core.controller import Method

    mparams = mjx_params(limits)
    base, params = scenarios(pool, seed)

    def one(prm):
        tr = mb.rollout(prm, Method[method.upper()], steps, True, mparams)[2]
        return tr.ctrl, tr.base.force, tr.qpos[0], tr.qvel[0]

    ctrl, force, qpos0, qvel0 = jax.jit(jax.vmap(one, in_axes=(_axes(base, params),)))(params)
    mc = mb.c_model_for(base, mparams)
    initial, control = open_loop_controls(mc, ctrl, force, np.asarray(qpos0)[0],
                                          np.asarray(qvel0)[0])
    return mc, initial, control


def bench_c(mc, initial, control, batch: int, threads: int, chunk: int) -> dict:
    import mujoco
    from mujoco import rollout

    spec = mujoco.mjtState.mjSTATE_CTRL | mujoco.mjtState.mjSTATE_XFRC_APPLIED
    pool, nstep, _ = control.shape
    datas = [mujoco.MjData(mc) for _ in range(threads)]
    total = 0.0
    with rollout.Rollout(nthread=threads) as runner:
        runner.rollout(mc, datas, initial[None], control[:1, :10], control_spec=spec)  # warm-up
        for start in range(0, batch, chunk):
            idx = np.arange(start, min(start + chunk, batch)) % pool
            ctl = np.ascontiguousarray(control[idx])
            t0 = time.perf_counter()
            runner.rollout(mc, datas, initial[None], ctl, control_spec=spec)
            total += time.perf_counter() - t0
    return {"impl": "mujoco-c", "batch": batch, "physics_steps": batch * nstep,
            "limits": bool(mc.jnt_limited.any()),
            "threads": threads, "run_s": total, "physics_steps_per_s": batch * nstep / total}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--batches", type=int, nargs="+", default=[64, 256])
    ap.add_argument("--steps", type=int, default=200, help="control ticks (0.01 s each)")
    ap.add_argument("--method", choices=["previous", "proposed"], default="proposed")
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--c-threads", type=int, default=os.cpu_count())
    ap.add_argument("--c-pool", type=int, default=64, help="MJX scenarios recorded for C")
    ap.add_argument("--c-chunk", type=int, default=256, help="C scenarios per rollout call")
    ap.add_argument("--no-c", action="store_true", help="skip MuJoCo C")
    ap.add_argument("--limits", action="store_true",
                    help="also with the robot's limits on (MjxParams.with_limits())")
    ap.add_argument("--out", default=None, help="JSON output path")
    args = ap.parse_args(argv)

    from lipmjax.runtime.xla_flags import avoid_mjx_cpu_deadlock

    # the same guard the sweep CLI applies (before JAX initialises); True if this script set it
    flag_set = avoid_mjx_cpu_deadlock()
    import jax
    import mujoco

    rows = []
    for limits in (False, True) if args.limits else (False,):
        for b in args.batches:
            r = bench_mjx(args.method, b, args.steps, args.repeats, args.seed, limits)
            rows.append(r)
            print(f"mjx batch {b} limits {limits}: {r['physics_steps_per_s']:.3g} physics "
                  f"steps/s (compile {r['compile_s']:.1f} s)", file=sys.stderr)
        if not args.no_c:
            pool = min(args.c_pool, max(args.batches))
            mc, initial, control = record_controls(args.method, pool, args.steps, args.seed,
                                                   limits)
            for b in args.batches:
                r = bench_c(mc, initial, control, b, args.c_threads, args.c_chunk)
                rows.append(r)
                print(f"C batch {b} limits {limits}: {r['physics_steps_per_s']:.3g} physics "
                      "steps/s", file=sys.stderr)

    print(f"\n{args.method} method, {args.steps} ticks x {rows[0]['substeps']} physics steps, "
          f"device {rows[0]['device']}\n")
    print("| engine | limits | batch | physics steps/s | scenario ticks/s | trace s | compile s "
          "| run s |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        on = "on" if r["limits"] else "off"
        if r["impl"] == "mjx":
            print(f"| MJX (JAX {jax.__version__}) | {on} | {r['batch']} "
                  f"| {r['physics_steps_per_s']:.3g} "
                  f"| {r['scenario_ticks_per_s']:.3g} | {r['trace_s']:.1f} | {r['compile_s']:.1f} "
                  f"| {r['run_s']:.2f} |")
        else:
            print(f"| MuJoCo C {mujoco.__version__}, {r['threads']} threads, open loop | {on} | "
                  f"{r['batch']} | {r['physics_steps_per_s']:.3g} | "
                  f"{r['physics_steps_per_s'] / rows[0]['substeps']:.3g} | - | - | "
                  f"{r['run_s']:.2f} |")
    if args.out:
        meta = {"command": " ".join([sys.executable] + sys.argv), "date": time.strftime("%F %T"),
                "machine": platform.platform(), "processor": platform.processor(),
                "cpu_count": os.cpu_count(), "python": platform.python_version(),
                "jax": jax.__version__, "mujoco": mujoco.__version__,
                "mujoco_mjx": importlib.metadata.version("mujoco-mjx"),
                "xla_flags": os.environ.get("XLA_FLAGS", ""), "deadlock_flag_set": flag_set,
                "devices": [str(d) for d in jax.devices()]}
        with open(args.out, "w") as f:
            json.dump({"meta": meta, "args": vars(args), "results": rows}, f, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
