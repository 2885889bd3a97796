"""The trust fixes of 970aa4e against independent physics: the capture bound from a
first-principles simulation and per onset, ``regained`` for any rho / k, foot overlap only
between grounded soles, theta_L over arcs longer than pi, steps only after a real lift, and
the landing / reference rules (pedi2's regulator-ZMP landing, re-centred reference)."""

from __future__ import annotations

import json
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from lipmjax.app.cli import main as cli_main
from lipmjax.backends.point_mass import rollout
from lipmjax.core import capture, outcome
from lipmjax.core.controller import Method
from lipmjax.core.outcome import Criterion
from lipmjax.core.params import Params, as_arrays, set_by_name
from lipmjax.core.vec import Vec2, Vec3
from lipmjax.methods import previous
from lipmjax.sweep import reference

P = Params()
# mighty, written out here (not read from lipmjax) for the first-principles checks
G, Z0, MASS = 9.8, 0.26, 5.531
ZETA = math.sqrt(G / Z0)
R_MAX, L_MAX, T_MIN = 0.036, 0.242, 0.1  # sole lateral half width, widest step, quickest step
W_MIN = 0.084  # narrowest stance: the trailing leg lands at least this far beside the stance foot
FOOT_Y, R, Q = 0.042, 0.042, 1.5  # nominal foot position, oscillator r, lateral q
STEP_LIFT = 0.005  # falls.step_lift [m]
DT = 0.01

# 20 s: unpushed cycles, regained (a rho = 0.8 cycle needs ~8 s to settle); the horizon of
# tests/test_core.py's limit-cycle runs, so that the compilation cache serves one program
N_LONG = 2000
N_PUSH = 500  # 5 s: the pushed scenarios (the CLI's default horizon)


def _amplitude(rho: float = 1.0, k: float = 1.0) -> float:
    """Lateral ICP amplitude A on the cycle of eq. (9): gamma* sqrt(1 + q), gamma* from
    f(gamma*) = 0 (independent of lipmjax.core.oscillator)."""
    return R / (Q + 1.0) * math.sqrt(1.0 + math.log(rho) / k) * math.sqrt(1.0 + Q)


def _pushed(params, magnitude, duration, onset):
    return params.replace(push=params.push.replace(magnitude=magnitude, duration=duration,
                                                   onset=onset, toward_swing=True))


@pytest.fixture(scope="module")
def run():
    """One jitted rollout (record=True) for the whole module: one compile per (method, n)."""
    fn = jax.jit(rollout, static_argnums=(1, 2, 3))

    def go(params, method, n):
        return fn(as_arrays(params, jnp.float32), method, n, True)

    return go


@pytest.fixture(scope="module")
def unpushed(run):
    """The default parameters' unpushed 10 s rollout of each method: (outcome, trace)."""
    return {m: run(P, m, N_LONG)[1:] for m in Method}


def _feet_y(trace):
    """(pivot_y, swing_y) per tick: the soles at the tick's start labelled by its pivot."""
    feet = np.asarray(trace.foot_pos, np.float64)
    pivot = np.asarray(trace.pivot)
    rows = np.arange(len(pivot))
    return feet[rows, pivot, 1], feet[rows, 1 - pivot, 1]


# ------------------------------------------------- 1. capture bound from first principles

# [N s] the bisection's end width: 1e-10 N s after 60 halvings of [0, 40] N s; the comparison
# allows float64 rounding of the ~60 closed-form steps, orders of magnitude below this
BISECT_TOL = 1e-7
CAPTURE_OFFSETS = (-0.03, 0.0, 0.015, 0.06)  # [m] pre-push ICP from the stance ankle


def _captured(impulse: float, offset: float, n_steps: int) -> bool:
    """The ideal lateral LIPM controller with alternating legs: the ZMP at the support's edge
    toward the push, a step every t_min. The outer leg steps onto the ICP if within reach of
    the inner (stance) foot, else l_max out; the inner leg then comes in to w_min beside the
    outer foot (its own side: it cannot cross). Captured iff the ICP lies in the support after
    a step (the ZMP holds it there)."""
    inner, outer = 0.0, None  # stance ankle; the outer foot is up, ready to step
    xi = offset + impulse / (MASS * ZETA)  # instantaneous velocity change J / m
    grow = math.exp(ZETA * T_MIN)
    for k in range(n_steps):
        top = (outer if outer is not None else inner) + R_MAX
        if inner - R_MAX <= xi <= top:
            return True
        if k % 2 == 0:  # the outer leg swings: the inner sole alone supports
            p = inner + R_MAX
            xi = p + (xi - p) * grow  # xi' = zeta (xi - p), exactly over t_min
            outer = inner + min(L_MAX, max(xi - inner, W_MIN))
        else:  # the inner leg swings: the outer sole alone supports
            p = outer + R_MAX
            xi = p + (xi - p) * grow
            inner, outer = outer - W_MIN, outer
    top = (outer if outer is not None else inner) + R_MAX
    return inner - R_MAX <= xi <= top


def _largest_impulse(offset: float, n_steps: int) -> float:
    lo, hi = 0.0, 40.0
    assert _captured(lo, offset, n_steps) and not _captured(hi, offset, n_steps)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _captured(mid, offset, n_steps) else (lo, mid)
    return lo


@pytest.mark.parametrize("offset", CAPTURE_OFFSETS)
def test_impulse_bounds_match_a_first_principles_capture_simulation(offset):
    bounds = capture.impulse_bounds(P, offset)
    for n, key in ((1, "impulse_1step"), (2, "impulse_2step"), (3, "impulse_3step"),
                   (60, "impulse_inf")):
        assert bounds[key] == pytest.approx(_largest_impulse(offset, n), abs=BISECT_TOL), key


# [m] float64 rounding of a few operations on lengths of 0.04 m
CLOSED_FORM_TOL64 = 1e-12


def test_lateral_bound_uses_the_smallest_offset_on_the_cycle():
    """The most permissive onset: the ICP at its extreme toward the pivot, foot_y - A from
    the pivot ankle toward the swing foot, i.e. on the push's side of the ankle (> 0)."""
    b = capture.lateral_bound(P)
    expect = FOOT_Y - R / (Q + 1.0) * math.sqrt(1.0 + Q)
    assert expect > 0.0
    assert b["icp_offset"] == pytest.approx(expect, abs=CLOSED_FORM_TOL64)
    assert b["impulse_inf"] == pytest.approx(_largest_impulse(expect, 60), abs=BISECT_TOL)
    # the old sign, -(foot_y + A), allowed about 13.2 N s, and Koolen's recursion, which lets every
    # lateral step advance, 10.4 N s
    assert b["impulse_inf"] < 6.0


# ----------------------------------------------------------- 2. per-onset pre-push ICP

# the 10 ms zero-order hold makes the discrete cycle's ZMP amplitude about 1.6 % larger than
# r (docs/model.md), hence the ICP amplitude too: 2 % of A
AMPLITUDE_TOL = 0.02 * _amplitude()
# [m] the pivot switches when the ZMP enters the swing sole; the last tick before it samples
# the ICP up to one tick early, and the ICP moves about 0.1 m/s there: 1 mm, plus the hold's
# 1.6 % amplitude excess (0.4 mm)
SWITCH_OFFSET_TOL = 0.0015
# [m] the sweep's unpushed rollout is another compiled program (800 ticks, bitwise equal on
# XLA CPU today): XLA may contract a*b+c into FMAs differently, a float32 ulp of ~0.05 m
# (4e-9 m) per operation, here and there over the ticks
CYCLE_MATCH_TOL = 1e-6


@pytest.mark.parametrize("method", list(Method))
def test_onset_offsets_span_the_cycle(unpushed, method):
    _, trace = unpushed[method]
    t = np.asarray(trace.t)
    pivot_y, swing_y = _feet_y(trace)
    icp_y = np.asarray(trace.command.icp.y, np.float64)
    steady = t >= 2.0
    # the ICP's distance from the pivot ankle toward the swing foot (the push's direction)
    off = ((icp_y - pivot_y) * np.sign(swing_y - pivot_y))[steady]
    amp = _amplitude()
    assert off.min() >= FOOT_Y - amp - AMPLITUDE_TOL and off.max() <= FOOT_Y + amp + AMPLITUDE_TOL
    # the lower end is reached: the ICP's extreme over the pivot foot
    assert off.min() == pytest.approx(FOOT_Y - amp, abs=AMPLITUDE_TOL)
    # ... and it is the offset of lateral_bound (the old code had -(foot_y + A) there)
    assert capture.lateral_bound(P)["icp_offset"] == pytest.approx(off.min(), abs=AMPLITUDE_TOL)
    # the upper end is where the pivot switches: the ZMP (q+1) gamma cos(wt) reaches the swing
    # sole's inner edge -(foot_y - r_max), the ICP gamma (cos wt - sqrt(q) sin wt) then
    gam = R / (Q + 1.0)
    wt = math.pi - math.acos((FOOT_Y - R_MAX) / ((Q + 1.0) * gam))
    top = FOOT_Y - gam * (math.cos(wt) - math.sqrt(Q) * math.sin(wt))
    assert off.max() == pytest.approx(top, abs=SWITCH_OFFSET_TOL)
    np.testing.assert_allclose(capture.onset_offsets(icp_y, pivot_y, swing_y)[steady], off,
                               rtol=0, atol=CLOSED_FORM_TOL64)


def test_sweep_capture_by_onset_reads_the_unpushed_cycle(unpushed):
    from lipmjax.scenarios.config import parse_config

    cfg = parse_config({"sweep": {"name": "trust", "methods": ["previous"], "horizon": 4.0,
                                  "output": "unused"},
                        "axes": {"magnitude": [10.0], "duration": [0.1],
                                 "onset": [2.0, 2.5], "direction": ["toward_swing"]}})
    onsets = np.arange(200, 800, 7) * DT
    got = reference.capture_by_onset(cfg, reference.unpushed_cycle(cfg, "previous", jnp.float32),
                                  onsets)
    _, trace = unpushed[Method.PREVIOUS]
    k = np.rint(onsets / DT).astype(int)
    pivot_y, swing_y = _feet_y(trace)
    off = capture.onset_offsets(np.asarray(trace.command.icp.y, np.float64)[k], pivot_y[k],
                                swing_y[k])
    np.testing.assert_allclose(got["icp_offset"], off, atol=CYCLE_MATCH_TOL)
    np.testing.assert_allclose(got["onset"], onsets)
    for n, key in ((1, "impulse_1step"), (60, "impulse_inf")):
        expect = [_largest_impulse(o, n) for o in off[::10]]
        np.testing.assert_allclose(got[key][::10], expect,
                                   atol=CYCLE_MATCH_TOL * MASS * ZETA + BISECT_TOL)


# ----------------------------------------------------------------- 3. regained, any rho

# the discrete cycle's radius exceeds gamma* by about the hold's 1.6 %; the saturation onto
# the soles trims it a little: 4 % of gamma*
CYCLE_RADIUS_TOL = 0.04


@pytest.mark.parametrize("method", list(Method))
@pytest.mark.parametrize("rho,k", [(0.8, 1.0), (1.0, 2.0)])
def test_regained_on_the_eq9_cycle_for_any_rho(run, method, rho, k):
    params = set_by_name(set_by_name(P, "oscillator.rho", [0.0, rho]), "oscillator.k", k)
    _, out, trace = run(params, method, N_LONG)
    t = np.asarray(trace.t)
    y, v = np.asarray(trace.com_pos.y, np.float64), np.asarray(trace.com_vel.y, np.float64)
    gam = np.sqrt(y**2 + v**2 / (ZETA**2 * Q))[t >= 8.0]
    radius = R / (Q + 1.0) * math.sqrt(1.0 + math.log(rho) / k)  # f(gamma*) = 0, eq. (9)
    assert abs(gam.mean() / radius - 1.0) < CYCLE_RADIUS_TOL
    assert not bool(out.fell) and int(out.steps) >= 15
    assert bool(out.regained)


@pytest.mark.parametrize("method", list(Method))
def test_regulator_regained_means_at_rest(run, method):
    """rho = 0.2 < e^-1: no limit cycle, the COM settles at d_y without stepping."""
    _, out, _ = run(set_by_name(P, "oscillator.rho", [0.0, 0.2]), method, N_LONG)
    assert not bool(out.fell) and int(out.steps) == 0
    assert bool(out.regained)


def test_a_fall_is_not_regained(run):
    _, out, _ = run(_pushed(P, 50.0, 0.1, 2.44), Method.PREVIOUS, N_PUSH)
    assert bool(out.fell) and not bool(out.regained)


# ------------------------------------------------------- 4. overlap between grounded soles

def test_foot_overlap_only_between_grounded_soles():
    robot = as_arrays(P).robot
    com = Vec2(jnp.float32(0.0), jnp.float32(0.042))
    pivot = Vec2(jnp.float32(0.0), jnp.float32(0.042))

    def code(x, y, z):
        return int(outcome.fall_check(com, pivot, Vec3(*map(jnp.float32, (x, y, z))), robot))

    assert code(0.0, 0.042, 0.02) == Criterion.NONE  # passing above the pivot sole
    assert code(0.0, 0.042, 0.0) == Criterion.FOOT_OVERLAP  # standing on it
    assert code(0.0, 0.042 - 0.071, 0.0) == Criterion.FOOT_OVERLAP  # 1 mm of overlap
    assert code(0.0, 0.042 - 0.073, 0.0) == Criterion.NONE  # 1 mm apart (sole width 0.072)
    assert code(0.1, 0.042, 0.0) == Criterion.NONE  # ahead of it (sole length 0.099)


# -------------------------------------------------------- 5. theta_L over an arc > pi

# float32 fastmath.atan2 is within 2 ulp; angles of ~4 rad and a few operations around it
THETA_TOL32 = 2e-5
ARC_MARGIN = 1e-3  # [rad] keep samples off the arc's ends, where theta_L clips


def _theta_reference(phi, mag, y_lin):
    """theta_L by its definition: the counter-clockwise angle from p_Lin = y_Lin - i w to
    p_Z, over the arc to p_Lout, 2 acos(y_Lin / |p_Z|)."""
    start = math.atan2(-math.sqrt(mag**2 - y_lin**2), y_lin)
    ccw = np.mod(phi - start, 2.0 * np.pi)
    arc = 2.0 * math.acos(y_lin / mag)
    return ccw, arc, ccw / arc


_LIFT_PHASE = jax.jit(previous.lift_phase)


def _lift_phase(phi, mag, y_lin):
    p = mag * np.exp(1j * np.asarray(phi))
    theta = _LIFT_PHASE(jnp.asarray(p.real, jnp.float32), jnp.asarray(p.imag, jnp.float32),
                        jnp.full(p.shape, y_lin, jnp.float32))
    return np.asarray(theta, np.float64)


def test_lift_phase_rises_over_an_arc_longer_than_pi():
    mag, y_lin = 0.03, -0.01
    start = math.atan2(-math.sqrt(mag**2 - y_lin**2), y_lin)
    arc = 2.0 * math.acos(y_lin / mag)
    assert arc > math.pi
    phi = start + np.linspace(ARC_MARGIN, arc - ARC_MARGIN, 2001)
    theta = _lift_phase(phi, mag, y_lin)
    assert np.all(np.diff(theta) > 0.0)
    assert theta[0] < 0.01 and theta[-1] > 0.99
    np.testing.assert_allclose(theta, _theta_reference(phi, mag, y_lin)[2], atol=THETA_TOL32)
    # off the arc (before lift-off, below the pivot's inner edge): 0
    off = start + np.linspace(arc + ARC_MARGIN, 2.0 * np.pi - ARC_MARGIN, 2001)
    np.testing.assert_array_equal(_lift_phase(off, mag, y_lin), 0.0)


def test_lift_phase_on_a_short_arc_unchanged():
    mag, y_lin = 0.03, 0.01
    phi = np.linspace(-np.pi, np.pi, 2001)
    ccw, arc, ref = _theta_reference(phi, mag, y_lin)
    theta = _lift_phase(phi, mag, y_lin)
    on = (ccw > ARC_MARGIN) & (ccw < arc - ARC_MARGIN)
    np.testing.assert_allclose(theta[on], ref[on], atol=THETA_TOL32)
    after = (ccw > arc + ARC_MARGIN) & (ccw < np.pi - ARC_MARGIN)  # past p_Lout: lifted
    before = (ccw > np.pi + ARC_MARGIN) & (ccw < 2.0 * np.pi - ARC_MARGIN)
    assert after.any() and before.any()
    np.testing.assert_array_equal(theta[after], 1.0)
    np.testing.assert_array_equal(theta[before], 0.0)
    # |p_Z| <= |y_Lin|: undefined arc, theta_L = 0
    inside = _lift_phase(phi, 0.009, y_lin)
    np.testing.assert_array_equal(inside, 0.0)


# ---------------------------------------------------------- 6. tiny lifts are not steps

def test_a_lift_of_a_few_mm_is_no_step():
    """outcome.update over ticks: a 3 mm lift-and-reland in place, then a 20 mm step."""
    heights = [0.001, 0.003, 0.002, 0.0] + [0.0] * 5 + [0.004, 0.012, 0.02, 0.015, 0.006, 0.0]
    out = outcome.init_outcome(jnp.float32)
    f = jnp.float32
    lifted = False
    for tick, z in enumerate(heights):
        touchdown = lifted and z <= 0.0
        lifted = z > 0.0
        out = outcome.update(out, t_next=f((tick + 1) * DT), code=jnp.int32(Criterion.NONE),
                             touchdown=jnp.array(touchdown), swing_z=f(z),
                             lift_xy=Vec2(f(0.0), f(-0.042)), land_xy=Vec2(f(0.0), f(-0.042)),
                             step_lift=f(STEP_LIFT), step_shift=f(0.02),
                             saturated=jnp.array(False),
                             icp_out=f(0.0), width=f(0.0), impulse=Vec2(f(0.0), f(0.0)),
                             dt=f(DT))
    assert int(out.steps) == 1
    assert float(out.last_touchdown) == pytest.approx(len(heights) * DT)


def _real_steps(trace):
    """From a trace: (touchdowns, touchdowns whose lift since the previous one rose to
    falls.step_lift). Between touchdowns only the swing sole is off the floor."""
    z = np.asarray(trace.foot_pos, np.float64)[:, :, 2].max(axis=1)  # tick starts
    tds = np.flatnonzero(np.asarray(trace.command.touchdown))
    prev, real = 0, 0
    for k in tds:
        real += z[prev + 1:k + 1].max(initial=0.0) >= STEP_LIFT
        prev = k
    return len(tds), real


@pytest.mark.parametrize("method", list(Method))
def test_unpushed_steps_are_the_real_lifts(unpushed, method):
    out, trace = unpushed[method]
    n_td, real = _real_steps(trace)
    assert int(out.steps) == real >= 20


@pytest.mark.parametrize("method,magnitude,onset", [
    (Method.PREVIOUS, 25.0, 2.28),  # a 7 um lift at 2.85 s, relanded at once
    (Method.PROPOSED, 35.0, 2.0),  # a 2.8 mm lift-and-reland at 2.63 s, in the recovery
])
def test_a_push_with_a_lift_and_reland_counts_real_steps(run, method, magnitude, onset):
    _, out, trace = run(_pushed(P, magnitude, 0.1, onset), method, N_PUSH)
    assert not bool(out.fell)
    n_td, real = _real_steps(trace)
    assert n_td > real  # the scenario has a touchdown after a lift below step_lift
    assert int(out.steps) == real


# ------------------------------------------------------------------- 7. landing rules

# [m] pedi2's model differs in details from this one (explicit Euler, g 9.806652, h 0.02,
# sagittal poles): its own code on a point mass lands at about -0.14 m
PEDI2_LANDING_TOL = 0.015
# [m] float32 rounding of the midpoint of positions ~0.1 m
MIDPOINT_TOL32 = 1e-6
PUSH_50N = (50.0, 0.1, 2.44)


def _first_landing_y(trace, after):
    t = np.asarray(trace.t)
    k = np.flatnonzero(np.asarray(trace.command.touchdown) & (t >= after))[0]
    swing = 1 - int(np.asarray(trace.pivot)[k])
    return float(np.asarray(trace.foot_pos)[k + 1, swing, 1])  # where it landed


def test_regulator_zmp_landing_steps_wider(run):
    """pedi2's landing rule against pedi2's own code on a point mass, whose swing foot has no
    speed or swing-time bound: the legs' bounds (docs/paper.md) off for the comparison. With
    them on, the same push still lands wider under pedi2's rule (tests/test_cli.py)."""
    by = {}
    free = set_by_name(set_by_name(P, "swing.t_min", 0.0), "swing.v_max", 100.0)
    for target in ("icp", "regulator_zmp"):
        params = set_by_name(_pushed(free, *PUSH_50N), "landing.target", target)
        by[target] = run(params, Method.PREVIOUS, N_PUSH)[1:]
    (icp_out, icp_tr), (reg_out, reg_tr) = by["icp"], by["regulator_zmp"]
    assert float(reg_out.peak_width) >= float(icp_out.peak_width) + 0.05
    assert _first_landing_y(reg_tr, 2.44) == pytest.approx(-0.14, abs=PEDI2_LANDING_TOL)
    # the paper's sat(ICP, F_R) lands on the nominal side of the reachable range
    assert _first_landing_y(icp_tr, 2.44) == pytest.approx(-0.06, abs=PEDI2_LANDING_TOL)


@pytest.mark.parametrize("recenter", [True, False])
def test_recentered_reference_is_the_feet_midpoint(run, recenter):
    params = set_by_name(set_by_name(_pushed(P, *PUSH_50N), "landing.target", "regulator_zmp"),
                         "reference.recenter", recenter)
    _, out, trace = run(params, Method.PREVIOUS, N_PUSH)
    ref = np.asarray(trace.command.reference.y, np.float64)
    feet = np.asarray(trace.foot_pos, np.float64)
    mid = 0.5 * (feet[:, 0, 1] + feet[:, 1, 1])
    assert np.ptp(mid) > 0.01  # the push moved the feet's midpoint
    if recenter:
        np.testing.assert_allclose(ref, mid, atol=MIDPOINT_TOL32)
        np.testing.assert_allclose(np.asarray(trace.command.reference.x),
                                   np.asarray(trace.com_pos.x), atol=MIDPOINT_TOL32)
    else:
        np.testing.assert_array_equal(ref, float(P.oscillator.com_ref[1]))


def test_cli_landing_target(capsys):
    base = ["rollout", "--method", "previous", "--magnitude", "50", "--duration", "0.1",
            "--onset", "2.44", "--json"]
    widths = {}
    for target in ("icp", "regulator_zmp"):
        assert cli_main([*base, "--set", f"landing.target={target}"]) == 0
        widths[target] = json.loads(capsys.readouterr().out)["peak_width"]
    # with the legs' bounds (swing speed and time) pedi2's rule still steps 4 cm wider
    assert widths["regulator_zmp"] > widths["icp"] + 0.03
    assert cli_main([*base, "--set", "landing.target=zmp"]) == 2
    err = capsys.readouterr().err
    for word in ("'landing.target'", "'zmp'", "'icp'", "'regulator_zmp'"):
        assert word in err
