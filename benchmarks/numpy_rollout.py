"""NumPy baseline of the point-mass rollout, vectorised over scenarios.

The same model as ``lipmjax.backends.point_mass.rollout`` (docs/model.md, steps 1-12 of "One control
tick"), written the way one writes a NumPy simulator: every state variable is an array with
a leading batch axis of B scenarios, branches are ``np.where`` masks, and time is a plain
Python loop over ticks. It is the baseline the JAX backend is compared against in the
benchmarks, so it computes everything the JAX rollout computes (the legs' bounds on the swing
foot: reach, speed and swing time; the whole outcome: fall criteria, steps and touchdowns, ZMP
saturation time, peak ICP distance outside the support region, peak double-support width,
impulse, ``regained``), without tricks beyond ordinary vectorisation.

Only the push varies across the batch (``pushes``); every other parameter is the scalar
(or (2,)) leaf of ``params``. Step numbers in the comments are those of docs/model.md.

Usage::

    from lipmjax.core.params import Params
    out = numpy_rollout(Params(), "proposed", 400, pushes)   # pushes: dict of (B,) arrays

Run as a script for a one-off timing: ``python benchmarks/numpy_rollout.py [B] [n_steps]``.
"""

from __future__ import annotations

import numpy as np

from lipmjax.core import oscillator
from lipmjax.core.leg import HOVER
from lipmjax.core.outcome import SATURATION_EPS, Criterion
from lipmjax.core.push import SNAP_TICKS
from lipmjax.core.support import EDGE_EPS

__all__ = ["numpy_rollout", "PUSH_KEYS"]

PUSH_KEYS = ("magnitude", "duration", "onset", "direction", "toward_swing")

# Corner offsets of a sole, in units of its half extents, counter-clockwise from (+x, +y): the
# 4 edges of each sole and the 4 corner-to-same-corner bridges cover S's boundary (step 3).
_CORNERS = np.array([[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]])


# ----------------------------------------------------------------------------- geometry


def _in_sole(p, centre, half):
    """Closed sole rectangle test up to EDGE_EPS (steps 4 and 9). p, centre: (B, 2)."""
    return np.all(np.abs(p - centre) <= half + EDGE_EPS, axis=-1)


def _contains(c_a, c_b, half, p):
    """Whether p lies in S = sole + [c_a, c_b] (step 3): bounding box and the normal band."""
    lo = np.minimum(c_a, c_b) - half
    hi = np.maximum(c_a, c_b) + half
    box = np.all((p >= lo) & (p <= hi), axis=-1)
    d = c_b - c_a
    d2 = d[:, 0] ** 2 + d[:, 1] ** 2
    safe = d2 > 1e-18
    inv = 1.0 / np.sqrt(np.where(safe, d2, 1.0))
    nx = np.where(safe, -d[:, 1] * inv, 1.0)
    ny = np.where(safe, d[:, 0] * inv, 0.0)
    rel = p - c_a
    band = np.abs(nx * rel[:, 0] + ny * rel[:, 1]) <= np.abs(nx) * half[0] + np.abs(ny) * half[1]
    return box & band


def _segments(c_a, c_b, half):
    """The twelve segments covering S's boundary (step 3): 4 edges of each sole, then the
    4 corner-to-same-corner bridges. Returns (start, end), each (B, 12, 2)."""
    off = _CORNERS.astype(half.dtype) * half  # (4, 2)
    ca = c_a[:, None, :] + off  # (B, 4, 2)
    cb = c_b[:, None, :] + off
    start = np.concatenate([ca, cb, ca], axis=1)
    end = np.concatenate([np.roll(ca, -1, axis=1), np.roll(cb, -1, axis=1), cb], axis=1)
    return start, end


def _nearest(start, end, p):
    """Nearest point of the segments to p (B, 2), and its squared distance (B,)."""
    d = end - start
    rel = p[:, None, :] - start
    den = np.maximum(d[..., 0] ** 2 + d[..., 1] ** 2, 1e-12)
    t = np.clip((rel[..., 0] * d[..., 0] + rel[..., 1] * d[..., 1]) / den, 0.0, 1.0)
    q = start + t[..., None] * d
    d2 = (p[:, None, 0] - q[..., 0]) ** 2 + (p[:, None, 1] - q[..., 1]) ** 2  # (B, 12)
    i = np.argmin(d2, axis=1)[:, None]  # first minimum, as the JAX running minimum
    best = np.take_along_axis(q, i[..., None], axis=1)[:, 0]
    return best, np.take_along_axis(d2, i, axis=1)[:, 0]


def _sigmoid(x):
    """alpha of eq. (34), overflow-free."""
    return 0.5 * (1.0 + np.tanh(0.5 * x))


# ----------------------------------------------------------------------------- push (step 10)


def _in_ticks(t, dt):
    """Time in ticks, snapped onto a tick boundary within SNAP_TICKS."""
    k = t / dt
    nearest = np.round(k)
    return np.where(np.abs(k - nearest) < SNAP_TICKS, nearest, k)


# ----------------------------------------------------------------------------- rollout


def numpy_rollout(params, method: str, n_steps: int, pushes: dict, dtype=np.float64) -> dict:
    """Run ``n_steps`` ticks of ``method`` ("previous" or "proposed") for B pushes at once.

    ``params``: a :class:`lipmjax.core.params.Params` with scalar leaves (its push is ignored).
    ``pushes``: (B,) arrays "magnitude" [N], "duration" [s], "onset" [s], "direction" [deg]
    and "toward_swing" (bool). ``dtype``: np.float32 or np.float64, the precision of every
    float computation.

    Returns (B,) arrays "fell" (bool), "fall_time" [s] (-1 if none), "steps" (int32),
    "criterion" (int32, :class:`lipmjax.core.outcome.Criterion`), "com_pos" (B, 2) [m] final,
    plus the rest of the outcome: "com_vel" (B, 2), "foot_pos" (B, 2, 3), "last_touchdown",
    "touchdowns" (int32), "last_contact", "zmp_sat_time", "peak_icp_out", "peak_width",
    "impulse" (B, 2), "regained".
    """
    if method not in ("previous", "proposed"):
        raise ValueError(f"method must be 'previous' or 'proposed', got {method!r}")
    if int(np.asarray(params.landing.target)) != 0 or bool(np.asarray(params.reference.recenter)):
        raise NotImplementedError("the NumPy baseline runs the paper's rules only "
                                  "(landing.target = 'icp', reference.recenter = false)")
    dtype = np.dtype(dtype)
    f = lambda x: np.asarray(x, dtype)  # noqa: E731 - a scalar / vector leaf in dtype
    previous = method == "previous"

    rb, osc, reach, pv, pp = (params.robot, params.oscillator, params.reach, params.previous,
                              params.proposed)
    dt, mass, z0, g = f(params.dt), f(rb.mass), f(rb.z0), f(rb.g)
    half, foot_y, com_reach = f(rb.sole_half), f(rb.foot_y), f(rb.com_reach)
    q, rho, k_osc, r, com_ref = f(osc.q), f(osc.rho), f(osc.k), f(osc.r), f(osc.com_ref)
    w_min, w_max, length = f(reach.width_min), f(reach.width_max), f(reach.length)
    # what the legs allow (step 7b): the swing sole's largest move per tick; the swing time,
    # in ticks, before which it may not land (up to the tick snapping of step 10)
    leg_step = f(params.swing.v_max) * dt
    land_ticks = f(params.swing.t_min) / dt - SNAP_TICKS
    zeta = np.sqrt(g / z0)  # eq. (3)
    ch, sh = np.cosh(zeta * dt), np.sinh(zeta * dt)
    # previous method constants
    q_y, dy = q[1], com_ref[1]
    phase_im = -(q_y + 1.0) / (zeta * np.sqrt(q_y))  # eq. (11): Im p_Z per unit yd
    e1 = np.exp(f(-1.0))
    sigma = np.clip((rho[1] - e1) / (1.0 - e1), 0.0, 1.0)  # eq. (17)
    lift_gain = 0.5 * f(pv.h) / r * sigma  # eq. (16) without |p_Z| (1 - cos 2 pi theta)
    kp, kd = f(pv.kp), f(pv.kd)
    # proposed method constants
    h_p, a_p, v_max = f(pp.h), f(pp.a), f(pp.v_max)
    b_p, c_p, k_p, beyond = f(pp.b), f(pp.c), f(pp.k_p), f(pp.beyond_gain)
    v_xy_max, k_d = f(pp.v_xy_max), f(pp.k_d)

    # pushes
    mag = f(pushes["magnitude"]).reshape(-1)
    B = mag.shape[0]
    dur = f(pushes["duration"]).reshape(B)
    onset = f(pushes["onset"]).reshape(B)
    rad = np.deg2rad(f(pushes["direction"]).reshape(B))
    fixed_dir = np.stack([np.cos(rad), np.sin(rad)], axis=1)  # (B, 2)
    toward = np.asarray(pushes["toward_swing"], bool).reshape(B)
    s_on = _in_ticks(onset, dt)
    s_off = _in_ticks(onset + dur, dt)
    onset_tick = np.floor(s_on)

    # state (model.md "State")
    com = np.broadcast_to(f(params.initial.com_pos), (B, 2)).copy()
    vel = np.broadcast_to(f(params.initial.com_vel), (B, 2)).copy()
    feet = np.zeros((B, 2, 3), dtype)
    feet[:, 0, 1], feet[:, 1, 1] = foot_y, -foot_y
    fvel = np.zeros((B, 2, 3), dtype)
    pivot = np.where(com[:, 1] >= dy, 0, 1).astype(np.int32)
    air = np.zeros(B, np.int32)  # ticks the swing foot has been in the air
    push_dir = fixed_dir.copy()
    fell = np.zeros(B, bool)
    fall_time = np.full(B, -1.0, dtype)
    criterion = np.zeros(B, np.int32)
    steps = np.zeros(B, np.int32)
    last_td = np.full(B, -1.0, dtype)
    swing_peak = np.zeros(B, dtype)
    step_lift, step_shift = f(params.falls.step_lift), f(params.falls.step_shift)
    lift_xy = np.zeros((B, 2), dtype)  # where the swing sole last left the floor
    touchdowns = np.zeros(B, np.int32)
    last_contact = np.full(B, -1.0, dtype)
    td_icp = np.zeros((B, 3), dtype)  # lateral ICP - d_y at the last 3 touchdowns, latest first
    sat_time = np.zeros(B, dtype)
    peak_icp = np.zeros(B, dtype)
    peak_width = np.zeros(B, dtype)
    impulse = np.zeros((B, 2), dtype)

    for tick in range(n_steps):
        k = dtype.type(tick)

        # 1. observe
        grounded = feet[:, :, 2] <= 0.0  # (B, 2)
        icp = com + vel / zeta  # eqs. (19)-(20)
        lp = pivot == 0
        lp2 = lp[:, None]
        c_a = np.where(lp2, feet[:, 0, :2], feet[:, 1, :2])
        other = np.where(lp2, feet[:, 1, :2], feet[:, 0, :2])
        other_g = np.where(lp, grounded[:, 1], grounded[:, 0])
        c_b = np.where(other_g[:, None], other, c_a)  # eq. (4)

        # 2. desired ZMP, eqs. (6)-(8), both axes at once
        dev = com - com_ref
        gam2 = dev**2 + vel**2 / (zeta**2 * q)
        fg = 1.0 - rho * np.exp(k_osc * (1.0 - (q + 1.0) ** 2 * gam2 / r**2))
        zmp_des = com_ref + (q + 1.0) * (dev + fg * vel / zeta)

        # 3. saturate onto S (eq. 5 in 2-D); the ICP's distance to S for the outcome
        start, end = _segments(c_a, c_b, half)
        near, _ = _nearest(start, end, zmp_des)
        zmp = np.where(_contains(c_a, c_b, half, zmp_des)[:, None], zmp_des, near)
        _, icp_d2 = _nearest(start, end, icp)
        icp_out = np.where(_contains(c_a, c_b, half, icp), 0.0, np.sqrt(icp_d2 + 1e-30))

        # 4. pivot switching
        both = grounded[:, 0] & grounded[:, 1]
        new_pivot = np.where(both & _in_sole(zmp, other, half), 1 - pivot, pivot).astype(np.int32)
        lp = new_pivot == 0
        lp3 = lp[:, None]
        pivot_pos = np.where(lp3, feet[:, 0], feet[:, 1])  # (B, 3)
        swing_pos = np.where(lp3, feet[:, 1], feet[:, 0])
        swing_vel = np.where(lp3, fvel[:, 1], fvel[:, 0])
        side = np.where(swing_pos[:, 1] >= pivot_pos[:, 1], 1.0, -1.0).astype(dtype)
        air_sw = np.where(new_pivot != pivot, 0, air)  # the old pivot swings from the floor

        # 5. potential, eq. (30), with the ZMP held
        d = com - zmp
        phi = -(d[:, 0] * vel[:, 0] + d[:, 1] * vel[:, 1]) / (zeta * z0**2)

        # 6. landing position, eq. (18): clamp the ICP to the box F_R
        u_piv = side * pivot_pos[:, 1]
        inner = np.maximum(u_piv + w_min, side * (dy + side * foot_y))
        outer = np.maximum(u_piv + w_max, inner)
        land_x = np.clip(icp[:, 0], pivot_pos[:, 0] - length, pivot_pos[:, 0] + length)
        land_y = np.clip(icp[:, 1], np.minimum(side * inner, side * outer),
                         np.maximum(side * inner, side * outer))
        land = np.stack([land_x, land_y], axis=1)

        if previous:
            # 7. ZMP phase (eqs. 11-15), lift (eqs. 16-17), PD tracking (eq. 21)
            p_re = zmp[:, 1] - dy
            p_im = phase_im * vel[:, 1]
            s = -side  # mirror to a left pivot
            m_re, m_im = s * p_re, s * p_im
            y_lin = s * (pivot_pos[:, 1] - dy) - half[1]
            mag2 = p_re**2 + p_im**2
            defined = mag2 > y_lin**2
            absp = np.sqrt(np.where(defined, mag2, 1.0))
            w = np.sqrt(np.where(defined, mag2 - y_lin**2, 1.0))
            # p conj(p_Lin), p_Lin = y_Lin - i w
            re = m_re * y_lin - m_im * w
            im = m_re * w + m_im * y_lin
            arc = 2.0 * np.arccos(np.where(defined, y_lin / absp, 0.0))
            ang = np.arctan2(im, re)
            ang = np.where(ang <= arc - 2.0 * np.pi, ang + 2.0 * np.pi, ang)  # arcs over pi
            theta = np.clip(ang / np.maximum(arc, 1e-12), 0.0, 1.0)
            theta = np.where(defined, theta, 0.0)
            dz = lift_gain * np.sqrt(mag2) * (1.0 - np.cos(2.0 * np.pi * theta))
            target = np.concatenate([land, dz[:, None]], axis=1)
            th2 = theta**2
            stiff = kp * np.stack([th2, th2, np.ones_like(th2)], axis=1)
            new_vel = ((swing_vel - dt * stiff * (swing_pos - target))
                       / (1.0 + dt * kd + dt**2 * stiff))
        else:
            # 8. proposed: eq. (31) as printed (alpha of beta), eqs. (32)-(33) with b's sign
            # flipped, properties 6 and 7, tracking eq. (36)
            x = a_p * (swing_pos[:, 2] - h_p)
            beta = -(x - phi) - np.abs(x + phi)
            v_z = v_max * (2.0 * _sigmoid(beta) - 1.0)
            err = land - swing_pos[:, :2]
            gain = k_p * (_sigmoid(-b_p * phi) * (1.0 - c_p) + c_p)
            v_xy = gain[:, None] * np.where(swing_vel[:, :2] * err < 0.0, beyond, 1.0) * err
            speed = np.sqrt(v_xy[:, 0] ** 2 + v_xy[:, 1] ** 2 + 1e-30)
            v_xy = v_xy * np.minimum(1.0, v_xy_max / speed)[:, None]
            v_ref = np.concatenate([v_xy, v_z[:, None]], axis=1)
            new_vel = (swing_vel + dt * k_d * v_ref) / (1.0 + dt * k_d)
        new_pos = swing_pos + dt * new_vel

        # 7b. the legs' bounds: the horizontal move scaled to at most v_max dt, then clipped
        # into the reach box about the pivot sole on the swing leg's own side (+y for the left
        # foot, i.e. a right pivot); where either acts, the velocity is the bounded move / dt
        move = new_pos[:, :2] - swing_pos[:, :2]
        move2 = move[:, 0] ** 2 + move[:, 1] ** 2
        fast = move2 > leg_step**2
        scale = np.where(fast, leg_step / np.sqrt(np.where(fast, move2, 1.0)), 1.0)
        moved = swing_pos[:, :2] + move * scale[:, None]
        own = np.where(new_pivot == 1, 1.0, -1.0).astype(dtype)
        near_y, far_y = pivot_pos[:, 1] + own * w_min, pivot_pos[:, 1] + own * w_max
        lo = np.stack([pivot_pos[:, 0] - length, np.minimum(near_y, far_y)], axis=1)
        hi = np.stack([pivot_pos[:, 0] + length, np.maximum(near_y, far_y)], axis=1)
        bounded_xy = np.clip(moved, lo, hi)
        bounded = fast | np.any(bounded_xy != moved, axis=1)
        new_vel[:, :2] = np.where(bounded[:, None], (bounded_xy - swing_pos[:, :2]) / dt,
                                  new_vel[:, :2])
        new_pos[:, :2] = bounded_xy

        # 9. the floor (unloading rule, touchdown once the swing time allows, else a skim at
        # HOVER with no vertical velocity)
        was_g = swing_pos[:, 2] <= 0.0
        may_lift = _in_sole(zmp, pivot_pos[:, :2], half)
        may_land = (air_sw + 1).astype(dtype) >= land_ticks
        below = new_pos[:, 2] <= 0.0
        stays = was_g & (below | ~may_lift)
        touchdown = ~was_g & below & may_land
        skims = ~was_g & below & ~may_land
        new_pos[:, 2] = np.where(touchdown, 0.0, np.where(skims, HOVER, new_pos[:, 2]))
        new_pos = np.where(stays[:, None], swing_pos, new_pos)
        new_vel = np.where((stays | touchdown)[:, None], 0.0, new_vel)
        new_vel[:, 2] = np.where(skims, 0.0, new_vel[:, 2])
        new_air = np.where(new_pos[:, 2] > 0.0, air_sw + 1, 0).astype(np.int32)
        new_feet = np.stack([np.where(lp3, pivot_pos, new_pos), np.where(lp3, new_pos, pivot_pos)],
                            axis=1)
        new_fvel = np.stack([np.where(lp3, fvel[:, 0], new_vel),
                             np.where(lp3, new_vel, fvel[:, 1])], axis=1)

        # 10. push: direction fixed in the onset tick, the tick's average force
        lateral = np.stack([np.zeros(B, dtype), side], axis=1)  # pivot -> swing, feet at start
        at_onset = (k == onset_tick)[:, None]
        new_dir = np.where(at_onset, np.where(toward[:, None], lateral, fixed_dir), push_dir)
        frac = np.clip(np.minimum(k + 1.0, s_off) - np.maximum(k, s_on), 0.0, 1.0)
        force = (mag * frac)[:, None] * new_dir

        # 11. exact LIPM step (eqs. 1-2) with the ZMP and the force held
        u = zmp - force / (mass * zeta**2)
        x0 = com - u
        new_com = u + x0 * ch + vel / zeta * sh
        new_vel_com = x0 * zeta * sh + vel * ch

        # 12. outcome on the new state; fall criteria (lipmjax/core/outcome.py fall_check)
        t1 = dtype.type(tick + 1) * dt
        g_new = new_feet[:, :, 2] <= 0.0
        rel = new_feet[:, :, :2] - new_com[:, None, :]
        within = rel[..., 0] ** 2 + rel[..., 1] ** 2 <= com_reach**2
        reach_ok = np.any(g_new & within, axis=1)
        overlap = g_new[:, 0] & g_new[:, 1] & np.all(
            np.abs(new_feet[:, 0, :2] - new_feet[:, 1, :2]) < 2.0 * half, axis=1)
        code = np.where(~reach_ok, int(Criterion.COM_REACH),
                        np.where(overlap, int(Criterion.FOOT_OVERLAP), int(Criterion.NONE)))
        falls_now = code != Criterion.NONE
        sat = zmp_des - zmp
        saturated = sat[:, 0] ** 2 + sat[:, 1] ** 2 > SATURATION_EPS**2
        width = np.where(g_new[:, 0] & g_new[:, 1],
                         np.abs(new_feet[:, 0, 1] - new_feet[:, 1, 1]), 0.0)

        # commit where not fallen before this tick: after a fall the state is frozen
        live = ~fell
        l2, l3 = live[:, None], live[:, None, None]
        com = np.where(l2, new_com, com)
        vel = np.where(l2, new_vel_com, vel)
        feet = np.where(l3, new_feet, feet)
        fvel = np.where(l3, new_fvel, fvel)
        pivot = np.where(live, new_pivot, pivot)
        air = np.where(live, new_air, air)
        push_dir = np.where(l2, new_dir, push_dir)
        now = live & falls_now
        fall_time = np.where(now, t1, fall_time)
        criterion = np.where(now, code, criterion).astype(np.int32)
        # a step: a touchdown after a lift above step_lift, or step_shift or more from where
        # the sole left the floor (its place at the start of a tick in which it was grounded)
        lift_now = np.where(was_g[:, None], swing_pos[:, :2], lift_xy)
        shift = new_pos[:, :2] - lift_now
        shifted = shift[:, 0] ** 2 + shift[:, 1] ** 2 >= step_shift**2
        step = live & touchdown & ((swing_peak >= step_lift) | shifted)
        steps = steps + step
        last_td = np.where(step, t1, last_td)
        lift_xy = np.where(live[:, None], lift_now, lift_xy)
        td = live & touchdown
        touchdowns = touchdowns + td
        last_contact = np.where(td, t1, last_contact)
        offset = icp[:, 1] - dy  # the lateral ICP offset from d_y (ICP at the tick's start)
        td_icp = np.where(td[:, None], np.stack([offset, td_icp[:, 0], td_icp[:, 1]], axis=1),
                          td_icp)
        swing_peak = np.where(live, np.where(touchdown, 0.0, np.maximum(swing_peak,
                                                                      new_pos[:, 2])), swing_peak)
        sat_time = sat_time + np.where(live & saturated, dt, 0.0)
        peak_icp = np.where(live, np.maximum(peak_icp, icp_out), peak_icp)
        peak_width = np.where(live, np.maximum(peak_width, width), peak_width)
        impulse = impulse + np.where(l2, force * dt, 0.0)
        fell = fell | now

    # regained (model.md, end of "One control tick"; lipmjax/core/outcome.py set_regained)
    t_end = dtype.type(n_steps) * dt
    gam = np.sqrt((com[:, 1] - dy) ** 2 + vel[:, 1] ** 2 / (zeta**2 * q_y) + 1e-30)
    tol = f(params.falls.regained_tol)
    radius = oscillator.limit_cycle_radius(float(q_y), float(rho[1]), float(k_osc), float(r))
    period = 2.0 * np.pi / (zeta * np.sqrt(q_y))
    # stepping: 3 touchdowns or more, the last within one period of the end; then the gait is
    # periodic when the ICP offset at the last touchdown matches the one two before
    stepping = (touchdowns >= 3) & (last_contact >= 0.0) & (t_end - last_contact < period)
    periodic = np.abs(td_icp[:, 0] - td_icp[:, 2]) <= tol * r
    if radius > 0.0:
        back = np.where(stepping, periodic, np.abs(gam / radius - 1.0) < tol)
    else:  # no limit cycle (a regulator): regained = at rest
        back = gam * (q_y + 1.0) / r < tol

    return {
        "fell": fell,
        "fall_time": fall_time,
        "steps": steps.astype(np.int32),
        "criterion": criterion,
        "com_pos": com,
        "com_vel": vel,
        "foot_pos": feet,
        "last_touchdown": last_td,
        "touchdowns": touchdowns.astype(np.int32),
        "last_contact": last_contact,
        "zmp_sat_time": sat_time,
        "peak_icp_out": peak_icp,
        "peak_width": peak_width,
        "impulse": impulse,
        "regained": ~fell & back,
    }


def _main() -> None:
    import sys
    import time

    from lipmjax.core.params import Params

    B = int(sys.argv[1]) if len(sys.argv) > 1 else 4096
    n = int(sys.argv[2]) if len(sys.argv) > 2 else 400
    rng = np.random.default_rng(0)
    pushes = {"magnitude": rng.uniform(0.0, 60.0, B), "duration": rng.uniform(0.05, 0.2, B),
              "onset": rng.uniform(0.5, 3.0, B), "direction": rng.uniform(0.0, 360.0, B),
              "toward_swing": rng.random(B) < 0.5}
    for method in ("previous", "proposed"):
        for dtype in (np.float64, np.float32):
            t = time.perf_counter()
            out = numpy_rollout(Params(), method, n, pushes, dtype=dtype)
            dt = time.perf_counter() - t
            print(f"{method:9s} {np.dtype(dtype).name}: B={B} n={n} {dt:.2f} s "
                  f"({dt / n * 1e3:.2f} ms/tick), fell {out['fell'].mean():.2f}")


if __name__ == "__main__":
    _main()
