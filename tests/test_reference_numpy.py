"""The JAX point-mass rollout against the independent float64 NumPy reference
(tests/reference_numpy.py, written from docs/model.md), and the reference against the
closed-form LIPM step (CONTRIBUTING.md, "Tests": analytic and independent-implementation levels)."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from reference_numpy import lipm_step_modes, reference_rollout

from lipmjax.backends.point_mass import rollout
from lipmjax.core import stepping
from lipmjax.core.controller import Method
from lipmjax.core.params import Params, Plant, Push, as_arrays

# [m] agreement of COM, feet and ZMP between the JAX and NumPy rollouts, both in float64.
# The two evaluate the same formulas in a different order (hull vs hexagon projection, mode
# form vs cosh/sinh, logistic vs sigmoid), so they differ by rounding: ~1e-16 m per tick,
# amplified at most by the LIPM's unstable mode e^(zeta t) ~ 2e5 over 2 s, i.e. < 1e-10 m
# (observed: ~1e-15 m). A different discrete decision (pivot switch, lift, touchdown) shows up
# as millimetres, so anything above this bound is a real difference, not rounding.
AGREE_TOL = 1e-6
# [s] the saturation time is a sum of dt over saturated ticks; only its rounding may differ.
TIME_TOL = 1e-9
# Closed-form LIPM step vs the reference: a handful of float64 operations on O(0.1) values.
CLOSED_FORM_TOL = 1e-13
# Fine RK4 (2000 substeps, error ~ (zeta h)^4 per step) vs the exact step.
RK4_TOL = 1e-10

N_TICKS = 200  # 2 s at dt = 0.01 s
METHODS = [(Method.PREVIOUS, "previous"), (Method.PROPOSED, "proposed")]

# (b) lateral push from the pivot toward the swing foot (the paper's experiment): the swing
# foot steps out 13-16 mm beyond its nominal place.
PUSH_TOWARD_SWING = Push(magnitude=25.0, duration=0.1, onset=1.03, toward_swing=True)
# (c) fixed diagonal push, onset between ticks and a duration that is not a multiple of dt.
PUSH_DIAGONAL = Push(magnitude=30.0, duration=0.073, onset=0.8349, direction=30.0)
# (d) a push the robot does not survive (COM_REACH), to check the freeze after a fall.
PUSH_FALL = Push(magnitude=40.0, duration=0.1, onset=0.555, toward_swing=True)

SCENARIOS = {
    "unpushed": Params(),
    "toward_swing": Params(push=PUSH_TOWARD_SWING),
    "diagonal": Params(push=PUSH_DIAGONAL),
    "fall": Params(push=PUSH_FALL),
}


@pytest.fixture(scope="module")
def jax_rollouts():
    """x64 on for this module only (restored afterwards); one jitted rollout for both methods
    (the method's index traced, :func:`lipmjax.core.stepping.switch`: a scalar index runs that
    method's own stage), compiled once."""
    previous = jax.config.read("jax_enable_x64")
    jax.config.update("jax_enable_x64", True)
    methods = tuple(m for m, _ in METHODS)
    fn = jax.jit(lambda p, i: rollout(p, stepping.switch(methods, i), N_TICKS, record=True))

    def run(params, method):
        state, out, trace = fn(as_arrays(params, jnp.float64), methods.index(method))
        assert trace.com_pos.x.dtype == jnp.float64
        return {
            "com_pos": np.concatenate([trace.com_pos.array(), state.com_pos.array()[None]]),
            "com_vel": np.concatenate([trace.com_vel.array(), state.com_vel.array()[None]]),
            "foot_pos": np.concatenate([np.asarray(trace.foot_pos),
                                        np.asarray(state.feet.foot_pos)[None]]),
            "zmp": np.asarray(trace.command.zmp.array()),
            "pivot": np.asarray(trace.pivot),
            "steps": int(out.steps),
            "fell": bool(out.fell),
            "fall_time": float(out.fall_time),
            "criterion": int(out.criterion),
            "zmp_sat_time": float(out.zmp_sat_time),
            "peak_icp_out": float(out.peak_icp_out),
            "regained": bool(out.regained),
        }

    yield run
    jax.config.update("jax_enable_x64", previous)


def _first_bad_tick(err):
    bad = np.nonzero(err > AGREE_TOL)[0]
    return int(bad[0]) if bad.size else None


def _assert_agree(jx, ref):
    n = len(ref["zmp"])
    for key, axes in (("com_pos", 1), ("com_vel", 1), ("foot_pos", (1, 2)), ("zmp", 1)):
        err = np.abs(jx[key] - ref[key]).max(axis=axes)
        k = _first_bad_tick(err)
        assert k is None, (f"{key} differs by {err[k]:.3e} at tick {k} (of {n}): "
                           f"jax {jx[key][k].tolist()} ref {ref[key][k].tolist()}")
    piv = np.nonzero(jx["pivot"] != ref["pivot"])[0]
    assert piv.size == 0, (f"pivot differs from tick {piv[0]}: jax {jx['pivot'][piv[0]]} "
                           f"ref {ref['pivot'][piv[0]]}")
    for key in ("steps", "fell", "criterion", "regained"):
        assert jx[key] == ref[key], (key, jx[key], ref[key])
    assert abs(jx["fall_time"] - ref["fall_time"]) < TIME_TOL
    assert abs(jx["zmp_sat_time"] - ref["zmp_sat_time"]) < TIME_TOL
    assert abs(jx["peak_icp_out"] - ref["peak_icp_out"]) < AGREE_TOL


@pytest.mark.parametrize("scenario", list(SCENARIOS))
@pytest.mark.parametrize("method,name", METHODS, ids=[n for _, n in METHODS])
def test_jax_matches_reference(jax_rollouts, scenario, method, name):
    params = SCENARIOS[scenario]
    ref = reference_rollout(params, name, N_TICKS)
    _assert_agree(jax_rollouts(params, method), ref)
    if scenario == "fall":
        assert ref["fell"] and ref["criterion"] == 1  # COM_REACH
        k = int(round(ref["fall_time"] / params.dt))  # ticks done at the fall
        assert k < N_TICKS
        for key in ("com_pos", "com_vel", "foot_pos"):  # frozen afterwards
            assert np.array_equal(ref[key][k:], np.broadcast_to(ref[key][k], ref[key][k:].shape))
    else:
        assert not ref["fell"] and ref["steps"] >= 4


# (e) a 15 N toward-swing push on a point mass with every plant term on (docs/model.md "Plant
# terms"): the observer, the servos' tracking of its model, the ZMP lag, the lever arm and the
# swing leg's reaction
PLANT = Params(push=PUSH_TOWARD_SWING.replace(magnitude=15.0), plant=Plant(
    obs_tau=0.2, track_omega=20.0, zmp_tau=0.02, push_height=0.05, swing_mass=0.1,
    swing_tau=0.02))


@pytest.mark.parametrize("method,name", METHODS, ids=[n for _, n in METHODS])
def test_jax_matches_reference_with_the_plant_terms(jax_rollouts, method, name):
    ref = reference_rollout(PLANT, name, N_TICKS)
    _assert_agree(jax_rollouts(PLANT, method), ref)
    assert not ref["fell"] and ref["steps"] >= 4
    # the terms act: the COM's path differs from the paper's model by far more than rounding
    paper = reference_rollout(PLANT.replace(plant=None), name, N_TICKS)
    assert np.abs(ref["com_pos"] - paper["com_pos"]).max() > 1e-3


@pytest.mark.parametrize("method,name", METHODS, ids=[n for _, n in METHODS])
def test_scenarios_exercise_the_push(method, name):
    """(b) visibly steps out; (c) delivers its impulse along 30 degrees, split across ticks."""
    dt = Params().dt
    base = reference_rollout(SCENARIOS["unpushed"], name, N_TICKS)
    pushed = reference_rollout(SCENARIOS["toward_swing"], name, N_TICKS)

    def widest_stance(r):
        both = np.all(r["foot_pos"][:, :, 2] <= 0.0, axis=1)
        return np.abs(r["foot_pos"][both, 0, 1] - r["foot_pos"][both, 1, 1]).max()

    nominal = 2 * Params().robot.foot_y
    assert widest_stance(base) == pytest.approx(nominal, abs=1e-9)  # in place: nominal width
    assert widest_stance(pushed) > nominal + 0.01  # step-out of more than 1 cm
    # toward the swing foot: the swing foot at the onset tick is on the side of the force
    k_on = int(PUSH_TOWARD_SWING.onset / dt)
    swing = 1 - pushed["pivot"][k_on]
    lateral = np.sign(pushed["foot_pos"][k_on, swing, 1] - pushed["foot_pos"][k_on, 1 - swing, 1])
    assert np.all(np.sign(pushed["force"][pushed["force"][:, 1] != 0, 1]) == lateral)

    diag = reference_rollout(SCENARIOS["diagonal"], name, N_TICKS)
    impulse = diag["force"].sum(0) * dt
    d = math.radians(PUSH_DIAGONAL.direction)
    j = PUSH_DIAGONAL.magnitude * PUSH_DIAGONAL.duration
    np.testing.assert_allclose(impulse, [j * math.cos(d), j * math.sin(d)], atol=1e-12)
    partial = np.hypot(diag["force"][:, 0], diag["force"][:, 1])
    assert np.sum((partial > 0) & (partial < 0.999 * PUSH_DIAGONAL.magnitude)) == 2  # both ends
    assert not np.allclose(diag["foot_pos"], base["foot_pos"], atol=1e-3)


def test_reference_lipm_step_is_closed_form():
    """One tick of the reference rollout against the cosh/sinh solution of eqs. (1)-(2) with
    the ZMP and the tick's average push force held, and against a fine RK4 integration."""
    params = Params(
        initial=Params().initial.replace(com_pos=np.array([0.01, 0.012]),
                                         com_vel=np.array([0.08, -0.05])),
        push=Push(magnitude=12.0, duration=0.004, onset=0.0035, direction=30.0),
    )
    ref = reference_rollout(params, "proposed", 1)
    rb, dt = params.robot, params.dt
    zeta = math.sqrt(rb.g / rb.z0)
    frac = 0.004 / dt  # the push lies inside tick 0
    force = 12.0 * frac * np.array([math.cos(math.radians(30.0)), math.sin(math.radians(30.0))])
    np.testing.assert_allclose(ref["force"][0], force, atol=1e-12)
    x0, v0, zmp = ref["com_pos"][0], ref["com_vel"][0], ref["zmp"][0]
    u = zmp - force / (rb.mass * zeta**2)
    x1 = u + (x0 - u) * math.cosh(zeta * dt) + v0 / zeta * math.sinh(zeta * dt)
    v1 = (x0 - u) * zeta * math.sinh(zeta * dt) + v0 * math.cosh(zeta * dt)
    np.testing.assert_allclose(ref["com_pos"][1], x1, atol=CLOSED_FORM_TOL)
    np.testing.assert_allclose(ref["com_vel"][1], v1, atol=CLOSED_FORM_TOL)

    # RK4 of xdd = zeta^2 (x - x_Z) + F / m: the ODE itself, not its solution
    def acc(x):
        return zeta**2 * (x - zmp) + force / rb.mass

    x, v, n = x0.copy(), v0.copy(), 2000
    h = dt / n
    for _ in range(n):
        k1x, k1v = v, acc(x)
        k2x, k2v = v + 0.5 * h * k1v, acc(x + 0.5 * h * k1x)
        k3x, k3v = v + 0.5 * h * k2v, acc(x + 0.5 * h * k2x)
        k4x, k4v = v + h * k3v, acc(x + h * k3x)
        x = x + h / 6 * (k1x + 2 * k2x + 2 * k3x + k4x)
        v = v + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
    np.testing.assert_allclose(ref["com_pos"][1], x, atol=RK4_TOL)
    np.testing.assert_allclose(ref["com_vel"][1], v, atol=RK4_TOL)


def test_reference_every_tick_is_closed_form():
    """Every tick of a pushed reference rollout follows the cosh/sinh arc about
    u = zmp - F / (m zeta^2), with the recorded ZMP and force."""
    params = SCENARIOS["diagonal"]
    ref = reference_rollout(params, "previous", N_TICKS)
    rb, dt = params.robot, params.dt
    zeta = math.sqrt(rb.g / rb.z0)
    ch, sh = math.cosh(zeta * dt), math.sinh(zeta * dt)
    u = ref["zmp"] - ref["force"] / (rb.mass * zeta**2)
    x0, v0 = ref["com_pos"][:-1], ref["com_vel"][:-1]
    np.testing.assert_allclose(ref["com_pos"][1:], u + (x0 - u) * ch + v0 / zeta * sh,
                               atol=CLOSED_FORM_TOL)
    np.testing.assert_allclose(ref["com_vel"][1:], (x0 - u) * zeta * sh + v0 * ch,
                               atol=CLOSED_FORM_TOL)
    # and the mode form used inside the reference agrees with it
    xm, vm = lipm_step_modes(0.03, -0.2, 0.01, zeta, dt)
    assert xm == pytest.approx(0.01 + 0.02 * ch - 0.2 / zeta * sh, abs=CLOSED_FORM_TOL)
    assert vm == pytest.approx(0.02 * zeta * sh - 0.2 * ch, abs=CLOSED_FORM_TOL)


# Saturation puts the ZMP exactly on an edge or corner of a sole, c +- h; (c + h) - c can round
# to h + 1 ulp, so the closed-rectangle tests of pivot switching (model.md step 4) and may_lift
# (step 9) carry the slack EDGE_EPS. Without it the pivot is decided by rounding (found by this
# reference: the push below saturates the ZMP onto the outer edge of the just-landed left sole
# at tick 113, previous method).
PUSH_EDGE = Push(magnitude=25.0, duration=0.1, onset=1.0, toward_swing=True)


def test_sole_contains_its_own_edge(jax_rollouts):
    """The closed sole rectangle contains the point c + h that saturation produces."""
    from lipmjax.core import support
    from lipmjax.core.vec import Vec2

    centre = jnp.array([0.0, 0.04721679343187635], jnp.float64)  # a landed foot, tick 115 of (b)
    half = jnp.asarray(Params().robot.sole_half, jnp.float64)
    edge = centre + jnp.array([0.0, 1.0]) * half  # (c + h) - c rounds to h + 6.9e-18
    assert bool(support.in_sole(Vec2.of(edge), Vec2.of(centre), Vec2.of(half)))


def test_pivot_switch_on_sole_edge(jax_rollouts):
    params = Params(push=PUSH_EDGE)
    _assert_agree(jax_rollouts(params, Method.PREVIOUS),
                  reference_rollout(params, "previous", N_TICKS))
