"""Stepping in place on the rigid-body (MJX) model, both methods, against the point-mass model:
steps, measured-ZMP margins, swing clearance, torso tilt, foot drift; optionally the same
controller closed-loop on MuJoCo C physics, and a few pushes.

    python benchmarks/mjx_stepping.py --seconds 10 --closed-loop-c --pushes 10 20 30 \
        --out mjx_stepping.json

Prints a markdown table; writes JSON to ``--out``. CPU is fine (batch 1 per method).
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np


def _metrics(tr, o, dt: float) -> dict:
    import jax
    import jax.numpy as jnp

    from lipmjax.backends import mjx as mb
    from lipmjax.core import support
    from lipmjax.core.params import Params
    from lipmjax.core.vec import Vec2

    half = jnp.asarray(Params().robot.sole_half, jnp.float32)
    loaded = tr.foot_force > 1.0

    def phys_region(sole_pos, ld):
        a = jnp.where(ld[0], sole_pos[0, :2], sole_pos[1, :2])
        b = jnp.where(ld[1], sole_pos[1, :2], a)
        return support.SupportRegion(c_a=Vec2.of(a), c_b=Vec2.of(b), sole_half=Vec2.of(half))

    phys = np.asarray(jax.vmap(mb.support_margin)(jax.vmap(phys_region)(tr.sole_pos, loaded),
                                                  tr.zmp_meas))
    ctrl = np.asarray(jax.vmap(mb.support_margin)(tr.base.command.region, tr.zmp_meas))
    td = np.flatnonzero(tr.base.command.touchdown)
    starts = np.concatenate([[0], td[:-1] + 1])
    peaks = [float(tr.sole_low[a:b + 1, 1 - tr.base.pivot[b]].max()) for a, b in zip(starts, td)]
    ref_peaks = [float(tr.base.foot_pos[a:b + 1, 1 - tr.base.pivot[b], 2].max())
                 for a, b in zip(starts, td)]
    drift = np.abs(tr.sole_pos[:, :, :2] - tr.base.foot_pos[:, :, :2])
    grounded = tr.base.foot_pos[:, :, 2] <= 0
    err = (tr.zmp_meas - tr.base.command.zmp).array()
    w, x, y, z = tr.qpos[-1, 3:7]
    yaw = np.degrees(np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))
    return {
        "fell": bool(o.fell), "criterion": int(o.criterion), "steps": int(o.steps),
        "regained": bool(o.regained), "zmp_sat_time_s": float(o.zmp_sat_time),
        "zmp_margin_phys_min_m": float(phys.min()),
        "zmp_margin_ctrl_min_m": float(ctrl.min()),
        "zmp_margin_ctrl_median_m": float(np.median(ctrl)),
        "zmp_in_ctrl_region_fraction_1mm": float(np.mean(ctrl > -1e-3)),
        "zmp_error_rms_m": np.sqrt(np.mean(err**2, 0)).tolist(),
        "clearance_min_m": min(peaks[1:] or peaks),  # the first step: see clearance_first_m
        "clearance_first_m": peaks[0] if peaks else None,
        "clearance_mean_m": float(np.mean(peaks)), "ref_lift_mean_m": float(np.mean(ref_peaks)),
        "tilt_max_deg": float(np.degrees(tr.tilt.max())),
        "grounded_foot_drift_max_m": float(drift[grounded].max()),
        "com_y_amplitude_m": float(np.ptp(np.asarray(tr.base.com_pos.y)[len(tr.base.t) // 2:])
                                   / 2),
        "torso_yaw_end_deg": float(yaw),
        "touchdown_ticks": td.tolist(),
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--closed-loop-c", action="store_true", help="also MuJoCo C closed loop")
    ap.add_argument("--pushes", type=float, nargs="*", default=[],
                    help="push magnitudes [N], 0.1 s toward the swing foot at 2 s")
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)
    from lipmjax.runtime.xla_flags import MJX_CPU_DEADLOCK_FLAG, add_xla_flag

    add_xla_flag(MJX_CPU_DEADLOCK_FLAG)  # before JAX initialises (docs/mjx.md)

    import jax

    from lipmjax.backends import mjx as mb
    from lipmjax.backends.point_mass import rollout as pm_rollout
    from lipmjax.core.controller import Method
    from lipmjax.core.params import Params, as_arrays

    n = int(round(args.seconds / 0.01))
    mparams = as_arrays(mb.MjxParams())
    f_mjx = jax.jit(mb.rollout, static_argnums=(1, 2, 3))
    f_pm = jax.jit(pm_rollout, static_argnums=(1, 2, 3))
    results = {}
    for method in Method:
        p = as_arrays(Params())
        t0 = time.perf_counter()
        _, o, tr = f_mjx(p, method, n, True, mparams)
        tr = jax.tree_util.tree_map(np.asarray, jax.block_until_ready(tr))
        r = {"mjx": _metrics(tr, o, 0.01), "mjx_wall_s": time.perf_counter() - t0}
        _, opm, trpm = f_pm(p, method, n, True)
        amp = float(np.ptp(np.asarray(trpm.com_pos.y)[n // 2:]) / 2)
        r["point_mass"] = {"steps": int(opm.steps), "fell": bool(opm.fell),
                           "com_y_amplitude_m": amp}
        if args.closed_loop_c:
            t0 = time.perf_counter()
            _, oc, trc = mb.rollout_c(p, method, n, mparams)
            r["mujoco_c"] = _metrics(trc, oc, 0.01)
            com_diff = (trc.base.com_pos - tr.base.com_pos).array()
            r["mujoco_c"]["com_diff_max_m"] = float(np.abs(com_diff).max())
            r["mujoco_c_wall_s"] = time.perf_counter() - t0
        pushes = []
        for mag in args.pushes:
            pp = Params()
            pp = as_arrays(pp.replace(push=pp.push.replace(magnitude=mag, duration=0.1, onset=2.0,
                                                           toward_swing=True)))
            _, om, _ = f_mjx(pp, method, n, True, mparams)
            _, op, _ = f_pm(pp, method, n, True)
            pushes.append({"magnitude_N": mag, "mjx_fell": bool(om.fell),
                           "mjx_criterion": int(om.criterion), "point_mass_fell": bool(op.fell)})
        r["pushes"] = pushes
        results[method.name.lower()] = r
        print(f"{method.name.lower()}: done", file=sys.stderr)

    print(f"\nStepping in place, no push, {args.seconds:g} s\n")
    print("| method | engine | fell | steps | ZMP margin (phys) min mm "
          "| ZMP margin (ctrl) min / median mm | in ctrl region (1 mm) "
          "| clearance min / mean mm (ref mean) | tilt max deg | foot drift max mm "
          "| yaw at end deg |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for name, r in results.items():
        for eng in ("mjx", "mujoco_c"):
            if eng not in r:
                continue
            m = r[eng]
            print(f"| {name} | {eng} | {m['fell']} "
                  f"| {m['steps']} (point mass {r['point_mass']['steps']}) "
                  f"| {1e3 * m['zmp_margin_phys_min_m']:.2f} "
                  f"| {1e3 * m['zmp_margin_ctrl_min_m']:.1f} / "
                  f"{1e3 * m['zmp_margin_ctrl_median_m']:.1f} "
                  f"| {100 * m['zmp_in_ctrl_region_fraction_1mm']:.1f} % "
                  f"| {1e3 * m['clearance_min_m']:.1f} / {1e3 * m['clearance_mean_m']:.1f} "
                  f"({1e3 * m['ref_lift_mean_m']:.1f}) | {m['tilt_max_deg']:.2f} "
                  f"| {1e3 * m['grounded_foot_drift_max_m']:.1f} | {m['torso_yaw_end_deg']:.2f} |")
    if args.pushes:
        print("\n| method | push [N] x 0.1 s | MJX | point mass |\n|---|---|---|---|")
        for name, r in results.items():
            for q in r["pushes"]:
                mjx_label = f"fell ({q['mjx_criterion']})" if q["mjx_fell"] else "stands"
                print(f"| {name} | {q['magnitude_N']:g} | {mjx_label} "
                      f"| {'fell' if q['point_mass_fell'] else 'stands'} |")
    if args.out:
        with open(args.out, "w") as f:
            json.dump({"args": vars(args), "results": results}, f, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
