"""Closed-form capturability limits of the LIPM with an instantaneous step (Koolen et al.,
IJRR 2012, "Capturability-based analysis and control of legged locomotion, Part 1", and its
alternating-leg lateral form; docs/paper.md, "Limits no controller can beat") and the push
impulse they allow: the limits of an impulsive push, which the ideal-controller limit of
:mod:`lipmjax.core.limit` reduces to (its tests check it against them). The maps draw them as a
labelled reference.

No controller with these limits can recover an impulsive push that moves the ICP beyond d_inf
from the stance ankle. Where the ICP starts matters: while stepping in place it lies between
the feet, i.e. already on the swing side of the stance (pivot) ankle, so a push toward the
swing foot starts from an ICP (foot_y - A) to (foot_y + A) toward the push (A the ICP's
lateral amplitude on the cycle), depending on the onset. The bound therefore belongs to each
onset: :func:`onset_offsets` reads the pre-push ICP off the unpushed cycle of a method and
:func:`impulse_bounds` turns it into the N-step and any-step impulse limits.
:func:`lateral_bound` gives the most permissive one over the cycle (valid at every onset).

Host-side NumPy (the sweep runner computes the unpushed cycle; the report draws the bounds).
"""

from __future__ import annotations

import math

import numpy as np

from lipmjax.core.oscillator import limit_cycle_radius

# the quickest step (lift, swing, land) the bound assumes by default [s]: about the swing
# foot's PD rise-and-fall time (docs/paper.md)
T_MIN = 0.1
N_STEPS = 3  # the N-step limits reported besides the any-step one


def capture_distances(r_max: float, l_max: float, t_min: float, zeta0: float,
                      n_max: int = N_STEPS):
    """N-step capture limits on the ICP distance from the stance ankle [m].

    d_0 = r_max; d_N = (l_max + d_{N-1} - r_max) e + r_max with e = exp(-zeta t_min);
    d_inf = r_max + l_max e / (1 - e). Returns (list d_0..d_n_max, d_inf).
    """
    e = math.exp(-zeta0 * t_min)
    d = [r_max]
    for _ in range(n_max):
        d.append((l_max + d[-1] - r_max) * e + r_max)
    return d, r_max + l_max * e / (1.0 - e)


def alternating_distances(r_max: float, l_max: float, w_min: float, t_min: float, zeta0: float,
                          n_max: int = N_STEPS):
    """Lateral N-step capture limits with alternating legs [m], from the stance (inner) ankle,
    the outer leg stepping first (docs/paper.md, "The closed forms are its limits"): every
    second step is the trailing leg's, which lands at least ``w_min`` on its own side of the
    stance foot. D_in[N] = (D_out[N-1] + l_max - r_max) e + r_max, D_out[N] = max(r_max,
    (D_in[N-1] - w_min - r_max) e + r_max), e = exp(-zeta t_min); d_inf = r_max +
    (l_max e - w_min e^2) / (1 - e^2). Returns (list D_in[0..n_max], d_inf)."""
    e = math.exp(-zeta0 * t_min)
    d_in, d_out = [r_max], [r_max]
    for _ in range(n_max):
        d_in.append(max(d_in[-1], (d_out[-1] + l_max - r_max) * e + r_max))
        d_out.append(max(d_out[-1], (d_in[-2] - w_min - r_max) * e + r_max))
    return d_in, r_max + (l_max * e - w_min * e * e) / (1.0 - e * e)


def impulse_bound(distance, icp_offset, mass: float, zeta0: float):
    """Largest impulse [N s] whose ICP shift J / (m zeta) keeps the ICP within ``distance``
    of the stance ankle, from an ICP ``icp_offset`` [m] away from it (toward the push).
    Elementwise over arrays of offsets."""
    return np.maximum(np.asarray(distance) - np.asarray(icp_offset), 0.0) * mass * zeta0


def _limits(params, t_min: float) -> dict:
    """The lateral closed forms with alternating legs (:func:`alternating_distances`): the
    maps' impulsive reference. Koolen's own recursion (:func:`capture_distances`) lets every
    step advance toward the push, which holds fore-aft but not sideways."""
    robot = params.robot
    zeta0 = math.sqrt(float(robot.g) / float(robot.z0))
    r_max = float(np.asarray(robot.sole_half)[1])
    l_max = float(params.reach.width_max)
    d, d_inf = alternating_distances(r_max, l_max, float(params.reach.width_min), t_min, zeta0)
    return {"r_max": r_max, "l_max": l_max, "t_min": t_min, "zeta0": zeta0,
            "mass": float(robot.mass), "d": d, "d_inf": d_inf}


def impulse_bounds(params, icp_offset, t_min: float = T_MIN) -> dict:
    """The lateral impulse limits for pre-push ICP offsets ``icp_offset`` [m] (scalar or
    array: the ICP's distance from the stance ankle toward the push, :func:`onset_offsets`).

    r_max = the sole's lateral half width (the ZMP's reach from the ankle), l_max =
    ``reach.width_max`` (the widest lateral step from the pivot), t_min the quickest step.
    Returns the assumptions and ``impulse_{N}step`` for N = 1..N_STEPS and ``impulse_inf``
    (arrays shaped like ``icp_offset``, or floats for a scalar).
    """
    lim = _limits(params, t_min)
    off = np.asarray(icp_offset, np.float64)
    out = {k: lim[k] for k in ("r_max", "l_max", "t_min", "d", "d_inf")}
    out["icp_offset"] = off if off.ndim else float(off)
    for n in range(1, N_STEPS + 1):
        j = impulse_bound(lim["d"][n], off, lim["mass"], lim["zeta0"])
        out[f"impulse_{n}step"] = j if off.ndim else float(j)
    j = impulse_bound(lim["d_inf"], off, lim["mass"], lim["zeta0"])
    out["impulse_inf"] = j if off.ndim else float(j)
    return out


def cycle_icp_amplitude(params) -> float:
    """Lateral ICP amplitude A [m] about d_y on the oscillator's limit cycle: gamma* sqrt(1+q)
    (the ICP dev + vel/zeta = gamma (cos wt - sqrt(q) sin wt) on the cycle of eq. (9))."""
    osc = params.oscillator
    q = float(np.asarray(osc.q)[1])
    gam = limit_cycle_radius(q, float(np.asarray(osc.rho)[1]), float(osc.k), float(osc.r))
    return gam * math.sqrt(1.0 + q)


def lateral_bound(params, t_min: float = T_MIN, icp_offset: float | None = None) -> dict:
    """The lateral (toward-swing) bounds for a robot parameter set, with their assumptions.

    ``icp_offset`` is the pre-push ICP distance from the stance ankle toward the push; by
    default the smallest one on the in-place limit cycle, foot_y - A: the ICP swings A about
    d_y between the feet, so toward the swing foot it starts at least foot_y - A from the
    stance ankle. That gives the most permissive bound, valid at every onset; the bound of one
    onset comes from :func:`onset_offsets`.
    """
    if icp_offset is None:
        icp_offset = float(params.robot.foot_y) - cycle_icp_amplitude(params)
    return impulse_bounds(params, icp_offset, t_min)


def onset_offsets(icp_y, pivot_y, swing_y) -> np.ndarray:
    """The pre-push ICP offset [m] toward a toward-swing push: (ICP - pivot ankle) projected on
    the push direction, from the pivot toward the swing foot. Arguments: the unpushed cycle's
    ICP, pivot sole and swing sole lateral positions at the onsets' ticks (arrays)."""
    direction = np.where(np.asarray(swing_y) >= np.asarray(pivot_y), 1.0, -1.0)
    return (np.asarray(icp_y, np.float64) - np.asarray(pivot_y, np.float64)) * direction


def capture_bounds(lateral: dict, by_onset: dict | None = None) -> dict:
    """The capture-bound overlay of the maps from :func:`lateral_bound`
    (``lateral``, the assumptions and the most permissive bound over the cycle) and, per method,
    the bound of each onset (``by_onset``: method -> the sweep manifest's ``capture`` entry).
    Returns {"lateral": ..., "per_method": {method: panel}}; a panel holds the onset curve and
    the most / least permissive values over its onsets."""
    per_method = {}
    for method, b in (by_onset or {}).items():
        inf, one = np.asarray(b["impulse_inf"], float), np.asarray(b["impulse_1step"], float)
        per_method[method] = {**b, "inf_max": float(inf.max()), "inf_min": float(inf.min()),
                              "one_max": float(one.max()), "one_min": float(one.min())}
    return {"lateral": lateral, "per_method": per_method}
