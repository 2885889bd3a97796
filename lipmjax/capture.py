"""Capturability limits of the LIPM with an instantaneous step (Koolen et al., IJRR 2012,
"Capturability-based analysis and control of legged locomotion, Part 1"), as NOTES.md states
them, and the push impulse they allow. No controller with these limits can recover a push that
moves the ICP beyond d_inf from the stance foot: the bound is drawn on every impulse map.
"""

from __future__ import annotations

import math

import numpy as np


def capture_distances(r_max: float, l_max: float, t_min: float, zeta0: float, n_max: int = 3):
    """N-step capture limits on the ICP distance from the stance ankle [m].

    d_0 = r_max; d_N = (l_max + d_{N-1} - r_max) e + r_max with e = exp(-zeta t_min);
    d_inf = r_max + l_max e / (1 - e). Returns (list d_0..d_n_max, d_inf).
    """
    e = math.exp(-zeta0 * t_min)
    d = [r_max]
    for _ in range(n_max):
        d.append((l_max + d[-1] - r_max) * e + r_max)
    return d, r_max + l_max * e / (1.0 - e)


def impulse_bound(distance: float, icp_offset: float, mass: float, zeta0: float) -> float:
    """Largest impulse [N s] whose ICP shift J / (m zeta) keeps the ICP within ``distance``
    of the stance ankle, from an ICP ``icp_offset`` [m] away from it (toward the push)."""
    return max(distance - icp_offset, 0.0) * mass * zeta0


def lateral_bound(params, t_min: float = 0.1, icp_offset: float | None = None) -> dict:
    """The lateral (toward-swing) bounds for a robot parameter set, with their assumptions.

    r_max = the sole's lateral half width (the ZMP's reach from the ankle), l_max =
    ``reach.width_max`` (the widest lateral step from the pivot), t_min = the quickest step
    (0.1 s by default: about the swing foot's PD rise-and-fall time). ``icp_offset`` is the
    pre-push ICP distance from the stance ankle toward the push; by default the smallest one on
    the in-place cycle, which gives the most permissive (still valid) bound.
    """
    robot = params.robot
    zeta0 = math.sqrt(float(robot.g) / float(robot.z0))
    r_max = float(np.asarray(robot.sole_half)[1])
    l_max = float(params.reach.width_max)
    d, d_inf = capture_distances(r_max, l_max, t_min, zeta0)
    if icp_offset is None:
        # On the rho = 1 cycle the ICP swings +-r/(q+1) sqrt(1+q) about d_y; the stance ankle is
        # at d_y +- foot_y, so toward the swing side the ICP is at least foot_y - that amplitude
        # *behind* the ankle: a negative offset.
        q = float(np.asarray(params.oscillator.q)[1])
        amp = float(params.oscillator.r) / (q + 1.0) * math.sqrt(1.0 + q)
        icp_offset = -(float(robot.foot_y) + amp)
    mass = float(robot.mass)
    return {
        "r_max": r_max, "l_max": l_max, "t_min": t_min, "icp_offset": icp_offset,
        "d": d, "d_inf": d_inf,
        "impulse_1step": impulse_bound(d[1], icp_offset, mass, zeta0),
        "impulse_inf": impulse_bound(d_inf, icp_offset, mass, zeta0),
    }
