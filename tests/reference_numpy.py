"""Independent float64 reference of the point-mass rollout, written from docs/model.md.

Plain scalar Python (``math``) with an explicit loop over ticks; NumPy only to hand back
arrays. Nothing is imported from lipmjax: ``params`` is any object shaped like
:class:`lipmjax.core.params.Params` with float / NumPy leaves (no batch axis). The structure
deliberately differs from the JAX code so that a physics bug in either shows up as a
disagreement:

* the support region S (eq. 4, model.md step 3) is the convex hull of the grounded soles'
  corners built by a monotone-chain hull, with a generic point-in-convex-polygon test and the
  nearest point over the hull's edges (the JAX code uses the hexagon's analytic form);
* eq. (31) is evaluated in its printed logistic form, alpha(beta(.)), not as tanh(min(.));
* the LIPM step is written in its mode form (stable / unstable exponentials).

One reading differs from a literal float test: the "closed" sole rectangles of steps 4 and 9
are tested with a slack of ``EDGE_EPS`` (see there), because saturation puts the ZMP exactly
on sole edges and corners.

Step numbers in the comments are the numbered list "One control tick, in order" of
docs/model.md.
"""

from __future__ import annotations

import math

import numpy as np

LEFT, RIGHT = 0, 1
SATURATION_EPS = 1e-6  # [m] model.md step 12: |zmp_des - zmp| above this counts as saturated
# [m] slack of the closed sole-rectangle tests (pivot switching, step 4; may_lift, step 9).
# Saturation (step 3) often puts the ZMP exactly on a sole's edge or corner, c +- h. In exact
# arithmetic that point is in the closed rectangle, but in floating point |(c + h) - c| can
# exceed h by one ulp, so an exact test decides the pivot by rounding. model.md fixes the slack
# at 1e-6 m (above float32 rounding, far below any physical length) for both precisions.
EDGE_EPS = 1e-6
# [m] the height at which a foot that reached the floor before it may land skims it (step 9):
# above the floor, so not grounded, far below any lift of the model.
HOVER = 1e-4
# [ticks] times within this of a tick boundary are snapped onto it (step 10); the swing-time
# test of step 9 allows the same slack.
SNAP = 1e-3


# ----------------------------------------------------------------------------- helpers


def _f(x) -> float:
    return float(np.asarray(x, dtype=np.float64))


def _v2(x) -> tuple[float, float]:
    a = np.asarray(x, dtype=np.float64).reshape(2)
    return float(a[0]), float(a[1])


def _logistic(x: float) -> float:
    """alpha of eq. (34), written to avoid overflow for large |x|."""
    if x >= 0.0:
        return 1.0 / (1.0 + math.exp(-x))
    e = math.exp(x)
    return e / (1.0 + e)


def _clamp(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else hi if x > hi else x


def _in_rect(p, centre, half) -> bool:
    """Closed rectangle test of a sole (model.md steps 4 and 9), up to ``EDGE_EPS``."""
    return (abs(p[0] - centre[0]) <= half[0] + EDGE_EPS
            and abs(p[1] - centre[1]) <= half[1] + EDGE_EPS)


def _corners(centre, half):
    cx, cy = centre
    hx, hy = half
    return [(cx - hx, cy - hy), (cx + hx, cy - hy), (cx + hx, cy + hy), (cx - hx, cy + hy)]


def _cross(o, a, b) -> float:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def _hull(points):
    """Convex hull, counter-clockwise, of a list of 2-D points (Andrew's monotone chain)."""
    pts = sorted(set(points))
    if len(pts) <= 2:
        return pts
    lower, upper = [], []
    for p in pts:
        while len(lower) >= 2 and _cross(lower[-2], lower[-1], p) <= 0.0:
            lower.pop()
        lower.append(p)
    for p in reversed(pts):
        while len(upper) >= 2 and _cross(upper[-2], upper[-1], p) <= 0.0:
            upper.pop()
        upper.append(p)
    return lower[:-1] + upper[:-1]


def _nearest_on_segment(p, a, b):
    ex, ey = b[0] - a[0], b[1] - a[1]
    den = ex * ex + ey * ey
    t = 0.0 if den == 0.0 else _clamp(((p[0] - a[0]) * ex + (p[1] - a[1]) * ey) / den, 0.0, 1.0)
    return (a[0] + t * ex, a[1] + t * ey)


def _project(p, hull):
    """Nearest point of the convex polygon ``hull`` (CCW) to ``p``, and its distance."""
    n = len(hull)
    inside = all(_cross(hull[i], hull[(i + 1) % n], p) >= 0.0 for i in range(n))
    if inside:
        return (p[0], p[1]), 0.0
    best, best_d = None, math.inf
    for i in range(n):
        q = _nearest_on_segment(p, hull[i], hull[(i + 1) % n])
        d = math.hypot(p[0] - q[0], p[1] - q[1])
        if d < best_d:
            best, best_d = q, d
    return best, best_d


def _ticks(t: float, dt: float) -> float:
    """Time in ticks, snapped onto a tick boundary within 1e-3 ticks (model.md step 10)."""
    k = t / dt
    return float(round(k)) if abs(k - round(k)) < SNAP else k


def lipm_step_modes(x, v, u, zeta, dt):
    """Exact LIPM step (eqs. 1-2 with the pivot point u held) in mode form:
    x - u = A e^{zeta t} + B e^{-zeta t}, A, B the unstable / stable mode amplitudes."""
    a = 0.5 * ((x - u) + v / zeta)
    b = 0.5 * ((x - u) - v / zeta)
    ep, em = math.exp(zeta * dt), math.exp(-zeta * dt)
    return u + a * ep + b * em, zeta * (a * ep - b * em)


# ----------------------------------------------------------------------------- rollout


def reference_rollout(params, method: str, n_steps: int) -> dict:
    """Run ``n_steps`` ticks of ``method`` ("previous" or "proposed") from the initial state.

    Returns per-tick float64 arrays "com_pos" (n+1, 2), "com_vel" (n+1, 2), "foot_pos"
    (n+1, 2, 3) (index k: the state at the start of tick k; index n: the final state),
    "zmp" (n, 2) the applied ZMP of each tick, "zmp_des" (n, 2), "pivot" (n,) the pivot during
    each tick (after switching), "force" (n, 2), and the outcome "steps", "fell",
    "fall_time" (-1 if none), "criterion" (0 none, 1 COM_REACH, 2 FOOT_OVERLAP),
    "zmp_sat_time", "peak_icp_out", "touchdowns" (every touchdown, steps or not),
    "last_touchdown" (time of the last step, -1 if none), "last_contact" (time of the last
    touchdown of any kind, -1 if none), "regained".

    After a fall the state is frozen; the controller still runs on the frozen state, so
    "zmp" and "pivot" of those ticks are what it commands there.
    """
    if method not in ("previous", "proposed"):
        raise ValueError(f"method must be 'previous' or 'proposed', got {method!r}")
    rb, osc, reach, pv, pp, ps = (params.robot, params.oscillator, params.reach,
                                  params.previous, params.proposed, params.push)
    dt = _f(params.dt)
    mass, z0, g = _f(rb.mass), _f(rb.z0), _f(rb.g)
    half = _v2(rb.sole_half)
    foot_y, com_reach = _f(rb.foot_y), _f(rb.com_reach)
    q, rho = _v2(osc.q), _v2(osc.rho)
    k_osc, r = _f(osc.k), _f(osc.r)
    com_ref = _v2(osc.com_ref)
    recenter = bool(np.asarray(params.reference.recenter))
    regulator_landing = int(np.asarray(params.landing.target)) == 1  # "regulator_zmp"
    step_lift, step_shift = _f(params.falls.step_lift), _f(params.falls.step_shift)
    t_min, v_leg = _f(params.swing.t_min), _f(params.swing.v_max)  # what the legs allow
    zeta = math.sqrt(g / z0)  # eq. (3)
    # the optional plant terms (model.md "Plant terms"); an absent section is all off
    pl = params.plant
    obs_tau, track_omega, zmp_tau, push_height, swing_mass, swing_tau = (
        (0.0,) * 6 if pl is None else
        (_f(pl.obs_tau), _f(pl.track_omega), _f(pl.zmp_tau), _f(pl.push_height),
         _f(pl.swing_mass), _f(pl.swing_tau)))
    k_obs = 1.0 - math.exp(-dt / obs_tau) if obs_tau > 0.0 else 1.0
    k_zmp = 1.0 - math.exp(-dt / zmp_tau) if zmp_tau > 0.0 else 1.0
    k_swing = 1.0 - math.exp(-dt / swing_tau) if swing_tau > 0.0 else 1.0
    c_p, c_d = 1.0 + track_omega**2 / zeta**2, 2.0 * track_omega / zeta**2

    # state (model.md "State")
    com = list(_v2(params.initial.com_pos))
    vel = list(_v2(params.initial.com_vel))
    feet = [[0.0, foot_y, 0.0], [0.0, -foot_y, 0.0]]
    fvel = [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]
    pivot = LEFT if com[1] - com_ref[1] >= 0.0 else RIGHT
    d0 = math.radians(_f(ps.direction))
    push_dir = (math.cos(d0), math.sin(d0))
    toward_swing = bool(np.asarray(ps.toward_swing))
    magnitude, duration, onset = _f(ps.magnitude), _f(ps.duration), _f(ps.onset)
    fell, fall_time, criterion = False, -1.0, 0
    steps, last_touchdown, swing_peak = 0, -1.0, 0.0
    air = 0  # ticks the swing foot has been in the air, from the start of its lift-off tick
    lift = (0.0, 0.0)  # where the swing sole last left the floor
    touchdowns, last_contact = 0, -1.0
    td_icp = []  # lateral ICP offset from d_y at each touchdown, oldest first
    sat_time, peak_icp_out = 0.0, 0.0

    pred_com, pred_vel, real_zmp = list(com), list(vel), list(com)  # the plant terms' state
    leg_acc = [0.0, 0.0]  # the swing leg's lagged acceleration (plant.swing_tau)
    rec_com, rec_vel, rec_feet = [tuple(com)], [tuple(vel)], [[list(f) for f in feet]]
    rec_zmp, rec_zdes, rec_pivot, rec_force = [], [], [], []

    for tick in range(n_steps):
        # 0. what the controller sees: the true COM state, or the observer's (plant.obs_tau)
        true_com, true_vel = com, vel
        if obs_tau > 0.0:
            com = [pred_com[j] + k_obs * (true_com[j] - pred_com[j]) for j in range(2)]
            vel = [pred_vel[j] + k_obs * (true_vel[j] - pred_vel[j]) for j in range(2)]
        # 1. observe
        grounded = [feet[0][2] <= 0.0, feet[1][2] <= 0.0]
        icp = (com[0] + vel[0] / zeta, com[1] + vel[1] / zeta)  # eqs. (19)-(20)
        other = 1 - pivot
        soles = [feet[pivot]] + ([feet[other]] if grounded[other] else [])
        corners = []
        for s in soles:
            corners += _corners((s[0], s[1]), half)
        region = _hull(corners)  # eq. (4)

        # the oscillator's reference (d_x, d_y): fixed, or (pedi2) the COM's x and the feet's
        # lateral midpoint, taken at the start of the tick
        ref = (com[0], 0.5 * (feet[0][1] + feet[1][1])) if recenter else com_ref

        # 2. desired ZMP, eqs. (6)-(8), per axis
        zdes = []
        for j in range(2):
            dev = com[j] - ref[j]
            gam = math.sqrt(dev * dev + vel[j] * vel[j] / (zeta * zeta * q[j]))
            fg = 1.0 - rho[j] * math.exp(k_osc * (1.0 - (q[j] + 1.0) ** 2 * gam * gam / (r * r)))
            zdes.append(ref[j] + (q[j] + 1.0) * (dev + fg * vel[j] / zeta))

        # 3. saturate onto S (eq. 5 in 2-D)
        zmp, _ = _project(zdes, region)

        # 4. pivot switching
        new_pivot = pivot
        if grounded[0] and grounded[1] and _in_rect(zmp, feet[other], half):
            new_pivot = other
        sw = 1 - new_pivot
        pfoot, sfoot, sv = feet[new_pivot], feet[sw], fvel[sw]
        side = 1.0 if sfoot[1] >= pfoot[1] else -1.0
        # air ticks of this swing foot: none if it is the old pivot (grounded) after a switch
        air_sw = 0 if new_pivot != pivot else air

        # 5. LIPM potential, eq. (30), with the ZMP held
        phi = -((com[0] - zmp[0]) * vel[0] + (com[1] - zmp[1]) * vel[1]) / (zeta * z0 * z0)

        # 6. landing position: the wanted point, then the nearest point of the box F_R of
        # eq. (18) to it (under both rules). F_R laterally, outward from the pivot: at least
        # width_min from it and not inside the nominal foot position; at most width_max from
        # it (unless the nominal position is farther); fore-aft within length of it.
        nominal = ref[1] + side * foot_y
        if regulator_landing:
            # pedi2's rule: fore-aft its sagittal poles (1, 0) with x_d following the COM,
            # i.e. the ICP itself; laterally the rho = 0 regulator's ZMP (eq. 6 with f = 1),
            # at least the nominal foot position
            reg_y = ref[1] + (q[1] + 1.0) * (com[1] - ref[1] + vel[1] / zeta)
            wanted = (icp[0], max(reg_y, nominal) if side > 0.0 else min(reg_y, nominal))
        else:
            wanted = icp  # eq. (18)
        if side > 0.0:
            y_in = max(pfoot[1] + _f(reach.width_min), nominal)
            y_lo, y_hi = y_in, max(pfoot[1] + _f(reach.width_max), y_in)
        else:
            y_in = min(pfoot[1] - _f(reach.width_min), nominal)
            y_lo, y_hi = min(pfoot[1] - _f(reach.width_max), y_in), y_in
        land = (_clamp(wanted[0], pfoot[0] - _f(reach.length), pfoot[0] + _f(reach.length)),
                _clamp(wanted[1], y_lo, y_hi))

        if method == "previous":
            # 7. ZMP phase, eqs. (11)-(17); PD tracking, eq. (21), by backward Euler
            pz = complex(zmp[1] - ref[1], -(q[1] + 1.0) * vel[1] / (zeta * math.sqrt(q[1])))
            s = -side
            p = s * pz
            y_lin = s * (pfoot[1] - ref[1]) - half[1]
            mag = abs(p)
            if mag * mag <= y_lin * y_lin:
                theta = 0.0
            else:
                w = math.sqrt(mag * mag - y_lin * y_lin)
                p_lin = complex(y_lin, -w)  # eq. (12)
                # the angle from p_Lin to p_Z, counter-clockwise in [0, 2 pi)
                ang = math.atan2((p * p_lin.conjugate()).imag, (p * p_lin.conjugate()).real)
                ang = ang % (2.0 * math.pi)
                arc = 2.0 * math.acos(y_lin / mag)  # arg(p_Lout / p_Lin), > pi if y_lin < 0
                if ang <= arc:
                    theta = ang / arc
                else:  # off the arc: just past p_Lout (up to pi) 1, else 0 (before p_Lin)
                    theta = 1.0 if ang <= math.pi else 0.0
            rho_y = rho[1]
            em1 = math.exp(-1.0)
            sigma = _clamp((rho_y - em1) / (1.0 - em1), 0.0, 1.0)  # eq. (17)
            dz = 0.5 * _f(pv.h) * abs(pz) / r * sigma * (1.0 - math.cos(2.0 * math.pi * theta))
            kp, kd = _f(pv.kp), _f(pv.kd)
            stiff = (kp * theta * theta, kp * theta * theta, kp)
            target = (land[0], land[1], dz)
            nv = [(sv[i] - dt * stiff[i] * (sfoot[i] - target[i]))
                  / (1.0 + dt * kd + dt * dt * stiff[i]) for i in range(3)]
        else:
            # 8. proposed method, eqs. (31)-(36)
            a_h = _f(pp.a) * (sfoot[2] - _f(pp.h))
            beta = -(a_h - phi) - abs(a_h + phi)  # eq. (35)
            vz = _f(pp.v_max) * (2.0 * _logistic(beta) - 1.0)  # eq. (31)
            # eqs. (32)-(33) with the sign of b flipped (model.md step 8)
            gain0 = _f(pp.k_p) * (_logistic(-_f(pp.b) * phi) * (1.0 - _f(pp.c)) + _f(pp.c))
            vref = []
            for i in range(2):
                err = land[i] - sfoot[i]
                gi = gain0 * (_f(pp.beyond_gain) if sv[i] * err < 0.0 else 1.0)  # property 6
                vref.append(gi * err)
            speed = math.hypot(vref[0], vref[1])
            vmax_xy = _f(pp.v_xy_max)
            if speed > vmax_xy:  # property 7
                vref = [vref[0] * vmax_xy / speed, vref[1] * vmax_xy / speed]
            vref.append(vz)
            kdd = _f(pp.k_d)
            nv = [(sv[i] + dt * kdd * vref[i]) / (1.0 + dt * kdd) for i in range(3)]  # eq. (36)
        nx = [sfoot[i] + dt * nv[i] for i in range(3)]

        # 7b. what the legs allow the swing sole: first its speed, a horizontal move of at
        # most v_max dt over the tick (direction kept), then its reach, a box about the pivot
        # sole on the swing leg's own side (the left foot on the +y side of the right one):
        # lateral offset width_min .. width_max, fore-aft within length. Where either acts,
        # the horizontal velocity is the bounded move over dt.
        mx, my = nx[0] - sfoot[0], nx[1] - sfoot[1]
        dist = math.hypot(mx, my)
        fast = dist > v_leg * dt
        if fast:
            mx, my = mx * (v_leg * dt / dist), my * (v_leg * dt / dist)
        own = 1.0 if new_pivot == RIGHT else -1.0
        y_near = pfoot[1] + own * _f(reach.width_min)
        y_far = pfoot[1] + own * _f(reach.width_max)
        bx = _clamp(sfoot[0] + mx, pfoot[0] - _f(reach.length), pfoot[0] + _f(reach.length))
        by = _clamp(sfoot[1] + my, min(y_near, y_far), max(y_near, y_far))
        if fast or bx != sfoot[0] + mx or by != sfoot[1] + my:
            nv = [(bx - sfoot[0]) / dt, (by - sfoot[1]) / dt, nv[2]]
        nx = [bx, by, nx[2]]

        # 9. the floor, and the swing time: a foot in the air may land only once it has been
        # lifted for t_min (its air ticks counting the one in progress, up to the tick
        # snapping of step 10); before that, reaching the floor it skims it at HOVER, vertical
        # velocity 0, unloaded
        was_grounded = sfoot[2] <= 0.0
        may_lift = _in_rect(zmp, pfoot, half)
        may_land = air_sw + 1 >= t_min / dt - SNAP
        touchdown = False
        if was_grounded and (nx[2] <= 0.0 or not may_lift):
            nx, nv = list(sfoot), [0.0, 0.0, 0.0]
        elif not was_grounded and nx[2] <= 0.0 and may_land:
            nx, nv = [nx[0], nx[1], 0.0], [0.0, 0.0, 0.0]
            touchdown = True
        elif not was_grounded and nx[2] <= 0.0:
            nx, nv = [nx[0], nx[1], HOVER], [nv[0], nv[1], 0.0]
        new_air = air_sw + 1 if nx[2] > 0.0 else 0
        new_feet = [None, None]
        new_fvel = [None, None]
        new_feet[new_pivot], new_fvel[new_pivot] = list(pfoot), list(fvel[new_pivot])
        new_feet[sw], new_fvel[sw] = nx, nv

        # 10. push: the tick's average force
        new_dir = push_dir
        if tick == math.floor(_ticks(onset, dt)):
            if toward_swing:
                new_dir = (0.0, 1.0 if sfoot[1] >= pfoot[1] else -1.0)
            else:
                new_dir = (math.cos(d0), math.sin(d0))
        frac = min(max(min(tick + 1.0, _ticks(onset + duration, dt)) - max(float(tick), _ticks(onset, dt)), 0.0), 1.0)
        force = (magnitude * frac * new_dir[0], magnitude * frac * new_dir[1])

        # 11. the realised ZMP (plant.track_omega, plant.zmp_tau: tracking of the observer's
        # model, a lag, then the nearest point of S), the push felt (plant.push_height), and
        # the exact integration of eqs. (1)-(2) of the true state with them held
        # plant.swing_mass: the soles' horizontal acceleration over the tick (a grounded sole is
        # at rest), lagged by plant.swing_tau, costs the ZMP swing_mass a / zeta^2: the ground's
        # ZMP is the lagged one plus that, in S, and the COM's is the ground's less it
        commanded = [sum(new_fvel[i][j] - fvel[i][j] for i in range(2)) / dt for j in range(2)]
        new_leg_acc = [leg_acc[j] + k_swing * (commanded[j] - leg_acc[j]) for j in range(2)]
        shift = [swing_mass * new_leg_acc[j] / zeta**2 for j in range(2)]
        realised = zmp
        if track_omega > 0.0 or zmp_tau > 0.0 or swing_mass > 0.0:
            wanted = list(zmp)
            if track_omega > 0.0:
                wanted = [zmp[j] + c_p * (true_com[j] - com[j]) + c_d * (true_vel[j] - vel[j])
                          for j in range(2)]
            lagged = [real_zmp[j] + k_zmp * (wanted[j] - real_zmp[j]) for j in range(2)]
            ground, _ = _project([lagged[j] + shift[j] for j in range(2)], region)
            realised = [ground[j] - shift[j] for j in range(2)]
        felt = force if push_height == 0.0 else tuple(f * (1.0 + push_height / z0) for f in force)
        ncom, nvel = [0.0, 0.0], [0.0, 0.0]
        npred, npred_vel = [0.0, 0.0], [0.0, 0.0]
        for j in range(2):
            u = realised[j] - felt[j] / (mass * zeta * zeta)
            ncom[j], nvel[j] = lipm_step_modes(true_com[j], true_vel[j], u, zeta, dt)
            # the observer's prediction: from what it saw, the commanded ZMP, no push
            npred[j], npred_vel[j] = lipm_step_modes(com[j], vel[j], zmp[j], zeta, dt)
        com, vel = true_com, true_vel

        rec_zmp.append(tuple(zmp))
        rec_zdes.append(tuple(zdes))
        rec_pivot.append(new_pivot)
        rec_force.append(force)

        # 12. outcome, and freezing after a fall
        if not fell:
            t1 = (tick + 1) * dt
            if was_grounded:  # the swing sole leaves the floor (if at all) from here
                lift = (sfoot[0], sfoot[1])
            # a step: a touchdown after a lift above step_lift, or step_shift or more from
            # where the sole left the floor
            shifted = math.hypot(nx[0] - lift[0], nx[1] - lift[1]) >= step_shift
            if touchdown and (swing_peak >= step_lift or shifted):
                steps += 1
                last_touchdown = t1
            if touchdown:
                touchdowns += 1
                last_contact = t1
                td_icp.append(icp[1] - ref[1])
            swing_peak = 0.0 if touchdown else max(swing_peak, nx[2])
            if math.hypot(zdes[0] - zmp[0], zdes[1] - zmp[1]) > SATURATION_EPS:
                sat_time += dt
            _, icp_out = _project(icp, region)
            peak_icp_out = max(peak_icp_out, icp_out)
            # fall criteria (lipmjax/core/outcome.py docstrings; docs/falls.md is not written)
            reach_ok = any(
                f[2] <= 0.0 and math.hypot(f[0] - ncom[0], f[1] - ncom[1]) <= com_reach
                for f in new_feet)
            overlap = (new_feet[sw][2] <= 0.0  # both soles on the floor
                       and abs(new_feet[0][0] - new_feet[1][0]) < 2.0 * half[0]
                       and abs(new_feet[0][1] - new_feet[1][1]) < 2.0 * half[1])
            code = 1 if not reach_ok else 2 if overlap else 0
            com, vel, feet, fvel = ncom, nvel, new_feet, new_fvel
            pred_com, pred_vel, real_zmp = npred, npred_vel, list(realised)
            leg_acc = new_leg_acc
            pivot, push_dir, air = new_pivot, new_dir, new_air
            if code:
                fell, fall_time, criterion = True, t1, code
        # else frozen: the tick counts, nothing moves and no metric accrues

        rec_com.append(tuple(com))
        rec_vel.append(tuple(vel))
        rec_feet.append([list(f) for f in feet])

    # regained (model.md, end of "One control tick"; falls.md): back in the steady gait of the
    # lateral oscillator. Stepping (3 touchdowns or more, the last within one cycle period of
    # the end): periodic, the lateral ICP offset from d_y at the last touchdown within
    # regained_tol r of that at the touchdown two before (the same foot). Not stepping: on the
    # limit cycle of eq. (9), whose radius solves f(gamma) = 0: (q+1)^2 gamma^2 / r^2 =
    # 1 + ln(rho) / k. No cycle (rho <= e^-k, a regulator): at rest.
    t_end = n_steps * dt
    ref_y = 0.5 * (feet[0][1] + feet[1][1]) if recenter else com_ref[1]
    dev = com[1] - ref_y
    gam = math.sqrt(dev * dev + vel[1] * vel[1] / (zeta * zeta * q[1]))
    tol = _f(params.falls.regained_tol)
    period = 2.0 * math.pi / (zeta * math.sqrt(q[1]))
    stepping = touchdowns >= 3 and last_contact >= 0.0 and t_end - last_contact < period
    if rho[1] > math.exp(-k_osc):
        if stepping:
            back = abs(td_icp[-1] - td_icp[-3]) <= tol * r
        else:
            radius = r / (q[1] + 1.0) * math.sqrt(1.0 + math.log(rho[1]) / k_osc)
            back = abs(gam / radius - 1.0) < tol
    else:  # no cycle: a regulator; regained = at rest
        back = gam * (q[1] + 1.0) / r < tol

    return {
        "com_pos": np.asarray(rec_com, np.float64),
        "com_vel": np.asarray(rec_vel, np.float64),
        "foot_pos": np.asarray(rec_feet, np.float64),
        "zmp": np.asarray(rec_zmp, np.float64).reshape(n_steps, 2),
        "zmp_des": np.asarray(rec_zdes, np.float64).reshape(n_steps, 2),
        "pivot": np.asarray(rec_pivot, np.int64),
        "force": np.asarray(rec_force, np.float64).reshape(n_steps, 2),
        "steps": steps,
        "fell": fell,
        "fall_time": fall_time,
        "criterion": criterion,
        "zmp_sat_time": sat_time,
        "peak_icp_out": peak_icp_out,
        "touchdowns": touchdowns,
        "last_touchdown": last_touchdown,
        "last_contact": last_contact,
        "regained": (not fell) and back,
    }
