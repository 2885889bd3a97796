"""Core physics against references: closed forms, the exact limit cycle, the paper's
properties, and invariants of the vmapped scan rollout."""

from __future__ import annotations

import json
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from lipmjax.app.cli import main as cli_main
from lipmjax.backends.point_mass import rollout
from lipmjax.core import dynamics, oscillator, stepping, support
from lipmjax.core.controller import Method
from lipmjax.core.params import ParameterError, Params, as_arrays, set_by_name, validate
from lipmjax.core.vec import Vec2
from lipmjax.methods import proposed

P = Params()
ZETA = math.sqrt(9.8 / 0.26)
PERIOD = oscillator.limit_cycle_period(ZETA, 1.5)
H = 0.025
R = 0.042

# float32 cosh/sinh of zeta*dt ~ 0.06 and positions ~ 0.1 m: a few ulp, about 1e-8 m
CLOSED_FORM_TOL32 = 1e-6
# the 0.01 s zero-order hold makes the discrete cycle's ZMP amplitude 1.6 % larger than r
# (docs/model.md); the acceptance band is 2 %
CYCLE_AMPLITUDE_TOL = 0.02
CYCLE_PERIOD_TOL = 0.02
# float32 segment projection of points ~0.25 m: rounding of a few ulp
PROJECTION_TOL32 = 1e-6
# [m] the batched and the single-scenario programs are compiled separately: XLA may contract
# a*b+c into one FMA in one and not the other (one float32 ulp per op, ~1e-8 m at 0.1 m)
VMAP_LENGTH_TOL = 1e-6


def _run(params, method, seconds, record=False):
    fn = jax.jit(rollout, static_argnums=(1, 2, 3))
    return fn(as_arrays(params), method, int(round(seconds / float(params.dt))), record)


# [s] the horizon of the short recorded runs here, as tests/test_trust.py's pushed runs and the
# CLI's default: one compiled program per method for all of them (the compilation cache)
SHORT = 5.0


# ------------------------------------------------------------------------- dynamics

def test_exact_step_matches_closed_form_and_rk4(x64):
    """lipm_step is the exact cosh/sinh solution, including a held force (vs fine RK4)."""
    x0, v0, zmp, f, m = np.array([0.03, -0.01]), np.array([0.2, -0.4]), np.array([0.01, 0.02]), np.array([3.0, -5.0]), 5.531
    for dt in (0.001, 0.01, 0.1, 0.5):
        x, v = (np.asarray(a) for a in dynamics.lipm_step(jnp.array(x0), jnp.array(v0), jnp.array(zmp), jnp.array(f), m, ZETA, dt))
        u = zmp - f / (m * ZETA**2)
        xa = u + (x0 - u) * np.cosh(ZETA * dt) + v0 / ZETA * np.sinh(ZETA * dt)
        va = (x0 - u) * ZETA * np.sinh(ZETA * dt) + v0 * np.cosh(ZETA * dt)
        np.testing.assert_allclose(x, xa, atol=1e-12)
        np.testing.assert_allclose(v, va, atol=1e-12)
        # an independent integrator of xdd = zeta^2 (x - zmp) + F/m
        n = 4000
        h = dt / n
        y = np.concatenate([x0, v0])
        rhs = lambda s: np.concatenate([s[2:], ZETA**2 * (s[:2] - zmp) + f / m])  # noqa: E731
        for _ in range(n):
            k1 = rhs(y)
            k2 = rhs(y + h / 2 * k1)
            k3 = rhs(y + h / 2 * k2)
            k4 = rhs(y + h * k3)
            y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        np.testing.assert_allclose(x, y[:2], rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(v, y[2:], rtol=1e-9, atol=1e-12)


def test_float32_step_matches_closed_form():
    x, v = dynamics.lipm_step(jnp.array([0.03, -0.01]), jnp.array([0.2, -0.4]), jnp.zeros(2), jnp.zeros(2), 5.5, ZETA, 0.01)
    xa = np.array([0.03, -0.01]) * np.cosh(ZETA * 0.01) + np.array([0.2, -0.4]) / ZETA * np.sinh(ZETA * 0.01)
    np.testing.assert_allclose(np.asarray(x), xa, atol=CLOSED_FORM_TOL32)


def test_phi_strictly_decreases_with_fixed_zmp():
    """dPhi/dt = -(xd^2 + zeta^2 (x - x_Z)^2) / (zeta z0^2) < 0 along every LIPM arc."""
    key = jax.random.PRNGKey(0)
    k1, k2, k3 = jax.random.split(key, 3)
    x0 = jax.random.uniform(k1, (256, 2), minval=-0.1, maxval=0.1)
    v0 = jax.random.uniform(k2, (256, 2), minval=-0.5, maxval=0.5)
    zmp = jax.random.uniform(k3, (256, 2), minval=-0.05, maxval=0.05)

    def arc(x, v, z):
        def body(c, _):
            x, v = c
            x, v = dynamics.lipm_step(x, v, z, jnp.zeros(2), 5.531, ZETA, 0.002)
            return (x, v), dynamics.potential(Vec2.of(x), Vec2.of(v), Vec2.of(z), ZETA, 0.26)
        return jax.lax.scan(body, (x, v), None, length=100)[1]

    phi = np.asarray(jax.vmap(arc)(x0, v0, zmp), np.float64)
    assert np.all(np.diff(phi, axis=1) < 0)


def test_icp_is_the_divergent_component_of_the_closed_form(x64):
    """eqs. (19)-(20) against the LIPM's closed form: with the ZMP p held, the ICP xi = x + v/zeta
    obeys xi(t) = p + (xi0 - p) e^(zeta t) exactly, and with p at the ICP the COM converges to
    it (the divergent mode is zero): the exact step of eqs. (1)-(2) must reproduce both."""
    c = jnp.array([0.02, -0.03], jnp.float64)
    v = jnp.array([0.1, 0.3], jnp.float64)
    p = jnp.array([0.01, 0.0], jnp.float64)
    xi0 = dynamics.icp(c, v, ZETA)
    zero = jnp.zeros(2, jnp.float64)
    for t in (0.01, 0.1, 0.5):
        x, xd = dynamics.lipm_step(c, v, p, zero, 5.531, ZETA, t)
        np.testing.assert_allclose(np.asarray(dynamics.icp(x, xd, ZETA)),
                                   np.asarray(p + (xi0 - p) * np.exp(ZETA * t)), rtol=1e-12)
    x, xd = dynamics.lipm_step(c, v, xi0, zero, 5.531, ZETA, 2.0)  # ZMP at the ICP
    np.testing.assert_allclose(np.asarray(x), np.asarray(xi0), atol=1e-6)  # e^-(zeta 2 s) ~ 5e-6
    np.testing.assert_allclose(np.asarray(xd), 0.0, atol=1e-4)
    expect = -((0.02 - 0.01) * 0.1 + (-0.03) * 0.3) / (ZETA * 0.26**2)
    phi = dynamics.potential(Vec2.of(c), Vec2.of(v), Vec2.of(p), ZETA, 0.26)
    assert float(phi) == pytest.approx(expect, rel=1e-12)


# ------------------------------------------------------------------------ support

def test_saturation_is_the_nearest_point_of_the_hull():
    """eq. (5) in 2-D against scipy's convex hull of the sole corners (float64 reference)."""
    from scipy.spatial import ConvexHull

    rng = np.random.default_rng(0)
    half = np.array([0.0495, 0.036])
    signs = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], float)
    for ca, cb in [((0, 0.042), (0, -0.042)), ((0.05, 0.1), (-0.03, -0.05)), ((0.0, 0.04), (0.0, 0.04)),
                   ((0.1, 0.0), (-0.1, 0.0))]:
        ca, cb = np.array(ca, float), np.array(cb, float)
        corners = np.concatenate([ca + signs * half, cb + signs * half])
        hull = ConvexHull(corners)
        region = support.SupportRegion(Vec2.of(ca), Vec2.of(cb), Vec2.of(half))
        pts = rng.uniform(-0.25, 0.25, (400, 2))
        proj = support.project(region, Vec2.of(pts)).array()
        for p, q in zip(pts, proj):
            if np.all(hull.equations @ np.append(p, 1.0) <= 1e-12):
                ref = p
            else:
                best = None
                for a, b in corners[hull.simplices]:
                    t = np.clip(np.dot(p - a, b - a) / np.dot(b - a, b - a), 0, 1)
                    c = a + t * (b - a)
                    if best is None or np.sum((p - c) ** 2) < np.sum((p - best) ** 2):
                        best = c
                ref = best
            np.testing.assert_allclose(q, ref, atol=PROJECTION_TOL32)


def test_single_sole_saturation_is_the_per_axis_clamp():
    half = jnp.array([0.0495, 0.036])
    c = jnp.array([0.01, 0.042])
    region = support.SupportRegion(Vec2.of(c), Vec2.of(c), Vec2.of(half))
    pts = jax.random.uniform(jax.random.PRNGKey(1), (500, 2), minval=-0.2, maxval=0.2)
    proj = jax.vmap(lambda p: support.project(region, Vec2.of(p)).array())(pts)
    np.testing.assert_allclose(np.asarray(proj), np.asarray(jnp.clip(pts, c - half, c + half)), atol=1e-7)


# --------------------------------------------------------------- the stepping cycle

@pytest.mark.parametrize("method", list(Method))
def test_unpushed_stepping_settles_on_the_limit_cycle(method):
    """From a small lateral offset, 20 s of clean alternating stepping in place."""
    _, out, tr = _run(P, method, 20.0, record=True)
    t = np.asarray(tr.t)
    late = t > 10.0
    zmp_y = np.asarray(tr.command.zmp.y)[late]
    amp = 0.5 * (zmp_y.max() - zmp_y.min())
    assert abs(amp / R - 1) < CYCLE_AMPLITUDE_TOL
    y = np.asarray(tr.com_pos.y)
    up = t[1:][(y[:-1] < 0) & (y[1:] >= 0)]
    period = np.diff(up[up > 10]).mean()
    assert abs(period / PERIOD - 1) < CYCLE_PERIOD_TOL
    z = np.asarray(tr.foot_pos)[late][:, :, 2]
    for foot in (0, 1):
        assert 0.8 * H <= z[:, foot].max() <= 1.05 * H
    assert not bool(out.fell)
    assert int(out.steps) >= 40
    pivots = np.asarray(tr.pivot)
    switches = np.flatnonzero(np.diff(pivots))
    assert len(switches) >= 40  # the pivot alternates every step
    assert bool(out.regained)


def test_limit_cycle_radius_closed_form():
    """f(gamma*) = 0 at the closed-form radius, and rho=1 gives r/(q+1)."""
    for rho in (0.5, 0.8, 1.0, 1.5):
        g = oscillator.limit_cycle_radius(1.5, rho, 1.0, R)
        assert float(oscillator.f_gamma(g**2, 1.5, rho, 1.0, R)) == pytest.approx(0.0, abs=1e-6)
    assert oscillator.limit_cycle_radius(1.5, 1.0, 1.0, R) == pytest.approx(R / 2.5)
    assert oscillator.limit_cycle_radius(1.5, 0.3, 1.0, R) == 0.0  # rho <= e^-k: regulator


# ------------------------------------------------------- paper properties 1-7

def test_vertical_velocity_properties_1_and_2():
    # |Phi| >= 1e-5: float32 evaluates 2 alpha(beta) - 1 to about 6e-8 absolute
    mag = jnp.logspace(-5, -1.3, 50)
    phi = jnp.concatenate([-mag[::-1], mag])
    for z in (0.0, 0.01, 0.024):
        vz = proposed.vertical_velocity(z, phi, H, 0.2, 100.0)
        assert np.all(np.sign(np.asarray(vz)) == np.sign(np.asarray(phi)))  # property 1
    for z in (0.026, 0.04):
        assert np.all(np.asarray(proposed.vertical_velocity(z, phi, H, 0.2, 100.0)) < 0)  # property 2
    # eq. (31) equals v_max tanh(min(Phi, a (h - z)))
    z = jnp.linspace(0, 0.05, 51)[:, None]
    np.testing.assert_allclose(np.asarray(proposed.vertical_velocity(z, phi, H, 0.2, 100.0)),
                               np.asarray(100.0 * jnp.tanh(jnp.minimum(phi, 0.2 * (H - z)))), atol=1e-4)


def test_horizontal_gain_properties_3_to_7():
    prm = P.proposed
    k = lambda phi: float(proposed.horizontal_gain(phi, prm.b, prm.c, prm.k_p))  # noqa: E731
    assert k(0.05) < k(0.0) < k(-0.05)  # properties 4 and 5
    assert k(1.0) == pytest.approx(prm.c * prm.k_p, rel=1e-3)
    assert k(-1.0) == pytest.approx(prm.k_p, rel=1e-3)
    # property 3: proportional to the error for a fixed Phi (below the speed bound)
    zero = Vec2(0.0, 0.0)
    v1 = proposed.horizontal_velocity(zero, zero, Vec2(0.001, 0.0), 0.0, prm)
    v2 = proposed.horizontal_velocity(zero, zero, Vec2(0.002, 0.0), 0.0, prm)
    assert float(v2.x) == pytest.approx(2 * float(v1.x), rel=1e-5)
    # property 6: moving away from the destination (passed it) raises the gain
    away = proposed.horizontal_velocity(zero, Vec2(-0.1, 0.0), Vec2(0.001, 0.0), 0.0, prm)
    assert float(away.x) == pytest.approx(prm.beyond_gain * float(v1.x), rel=1e-5)
    # property 7: bounded
    far = proposed.horizontal_velocity(zero, zero, Vec2(10.0, 10.0), -1.0, prm)
    assert float(jnp.sqrt(far.norm_sq())) == pytest.approx(prm.v_xy_max, rel=1e-5)


# ----------------------------------------------------------------------- pushes

@jax.jit  # one program for both methods: the index is traced (a scalar: one branch runs)
def _fell_grid(index, mags, durs, onsets):
    base = as_arrays(P)
    method = stepping.switch((Method.PREVIOUS, Method.PROPOSED), index)

    def one(m, d, o):
        p = base.replace(push=base.push.replace(magnitude=m, duration=d, onset=o, toward_swing=jnp.array(True)))
        return rollout(p, method, 600)[1].fell

    return jax.vmap(one)(mags, durs, onsets)


def _push_grid(method, mags, durs, onsets):
    g = np.array(np.meshgrid(mags, durs, onsets, indexing="ij")).reshape(3, -1).astype(np.float32)
    fell = _fell_grid((Method.PREVIOUS, Method.PROPOSED).index(method), *map(jnp.asarray, g))
    return g, np.asarray(fell)


def test_pushes_small_recovered_large_fall_and_proposed_beats_previous():
    """The paper's claim on lateral pushes from the support foot toward the swing side."""
    mags = np.array([2.0, 5.0, 20.0, 25.0, 30.0, 35.0, 150.0])
    durs = np.array([0.1, 0.15])
    onsets = 2.0 + np.linspace(0, PERIOD, 8, endpoint=False)
    g, f_prev = _push_grid(Method.PREVIOUS, mags, durs, onsets)
    _, f_prop = _push_grid(Method.PROPOSED, mags, durs, onsets)
    small, large = g[0] <= 5.0, g[0] >= 150.0
    assert not f_prev[small].any() and not f_prop[small].any()
    assert f_prev[large].all() and f_prop[large].all()
    only_proposed = (~f_prop) & f_prev
    assert only_proposed.sum() >= 5, "no push that only the proposed method recovers"


def test_delivered_impulse_between_ticks():
    """Onsets and durations between control ticks still deliver exactly magnitude x duration."""
    p = P.replace(push=P.push.replace(magnitude=13.0, duration=0.0737, onset=1.2345, direction=30.0))
    _, out, tr = _run(p, Method.PROPOSED, SHORT, record=True)
    j = np.asarray(out.impulse.array())
    assert np.linalg.norm(j) == pytest.approx(13.0 * 0.0737, rel=1e-5)
    np.testing.assert_allclose(j / np.linalg.norm(j), [math.cos(math.radians(30)), math.sin(math.radians(30))], atol=1e-5)
    f = np.linalg.norm(np.asarray(tr.force.array()), axis=1)
    assert (f > 0).sum() == 8  # [1.2345, 1.3082] s touches the ticks starting 1.23 .. 1.30 s


def test_toward_swing_is_lateral_toward_the_swing_foot():
    p = P.replace(push=P.push.replace(magnitude=5.0, duration=0.05, onset=2.0, toward_swing=True))
    _, _, tr = _run(p, Method.PREVIOUS, SHORT, record=True)
    k = int(round(2.0 / 0.01))
    pivot = int(np.asarray(tr.pivot)[k])
    feet = np.asarray(tr.foot_pos)[k]
    f = np.asarray(tr.force.array())[k]
    assert f[0] == 0.0 and np.sign(f[1]) == np.sign(feet[1 - pivot, 1] - feet[pivot, 1])


def test_fall_freezes_state_without_nan():
    p = P.replace(push=P.push.replace(magnitude=400.0, duration=0.3, onset=1.0, toward_swing=True))
    state, out, tr = _run(p, Method.PROPOSED, SHORT, record=True)
    assert bool(out.fell) and 1.0 < float(out.fall_time) < 2.0
    leaves = jax.tree_util.tree_leaves(state)
    assert all(np.isfinite(np.asarray(x, np.float64)).all() for x in leaves)
    k = int(round(float(out.fall_time) / 0.01))
    com = np.asarray(tr.com_pos.array())
    np.testing.assert_array_equal(com[k + 1], com[-1])  # frozen after the fall


# -------------------------------------------------------------------- invariants

def test_vmapped_batch_equals_python_loop():
    scen = [(0.0, 0.1, 1.0), (20.0, 0.1, 2.13), (35.0, 0.05, 2.5), (60.0, 0.2, 1.7), (12.0, 0.3, 2.9)]
    base = as_arrays(P)
    n = int(round(SHORT / float(P.dt)))
    names = tuple(m.name.lower() for m in Method)

    # one batched program for both methods: the method's index is traced and not batched (a
    # scalar: lax.switch runs that method's own stage on every row)
    @jax.jit
    def batched(index, *columns):
        def one(m, d, o):
            p = base.replace(push=base.push.replace(magnitude=m, duration=d, onset=o, toward_swing=jnp.array(True)))
            return rollout(p, stepping.switch(names, index), n)[1]
        return jax.vmap(one)(*columns)

    for index, method in enumerate(Method):
        batch = batched(index, *(jnp.array(c, jnp.float32) for c in zip(*scen)))
        # one scenario at a time: the CLI's program (the compilation cache serves it)
        single = jax.jit(rollout, static_argnums=(1, 2, 3))
        for i, s in enumerate(scen):
            push = P.push.replace(magnitude=s[0], duration=s[1], onset=s[2], toward_swing=True)
            o = single(as_arrays(P.replace(push=push)), method, n, False)[1]
            for name in ("fell", "steps", "criterion", "fall_time", "zmp_sat_time"):
                assert np.asarray(getattr(o, name)) == np.asarray(getattr(batch, name))[i], (method, s, name)
            np.testing.assert_allclose(np.asarray(o.peak_width), np.asarray(batch.peak_width)[i],
                                       rtol=0, atol=VMAP_LENGTH_TOL, err_msg=f"{method} {s}")


def test_new_values_do_not_recompile():
    traces = []

    def counted(params):
        traces.append(1)
        return rollout(params, Method.PROPOSED, 50)[1].steps

    fn = jax.jit(counted)
    base = as_arrays(P)
    fn(base)
    for name, value in [("push.magnitude", 10.0), ("proposed.k_p", 60.0), ("robot.z0", 0.3),
                        ("robot.sole_half", [0.05, 0.04]), ("dt", 0.005)]:
        fn(as_arrays(set_by_name(P, name, value)))
    assert len(traces) == 1


# [-] relative agreement of jax.grad with central differences in float64 over 2 s of stepping:
# the step is piecewise smooth (pivot switches, touchdowns and clamps happen on ticks, so a
# relative change of 1e-6 in a gain moves none of them); what is left is the differences'
# truncation (eps^2 terms) and rounding (1e-16 / eps), both far below 1e-5
GRAD_RTOL = 1e-5
FD_EPS = 1e-6  # relative step of the central differences


def test_gradients_match_finite_differences(x64):
    """d(final lateral COM + swing foot)/d(gain, push magnitude) by jax.grad through the whole
    lax.scan equals central finite differences (float64), for both methods. The push (20 N x
    0.1 s toward the swing foot at 1.5 s) sends the foot to the ICP, so the foot's horizontal
    gain matters (with the foot at its nominal target the derivative would be exactly 0)."""
    base = as_arrays(P, jnp.float64)
    names = ("proposed", "previous")

    def final_y(index, k_p, kd, magnitude):
        p = base.replace(proposed=base.proposed.replace(k_p=k_p),
                         previous=base.previous.replace(kd=kd), push=base.push.replace(
                             magnitude=magnitude, duration=jnp.float64(0.1),
                             onset=jnp.float64(1.5), toward_swing=jnp.array(True)))
        state, _, _ = rollout(p, stepping.switch(names, index), 200)
        return state.com_pos.y + state.stance.swing_pos.y

    # one compiled program gives both methods' values (for the differences) and gradients (the
    # method index traced: lax.switch runs the row's own method)
    vg = jax.jit(jax.value_and_grad(final_y, argnums=(1, 2, 3)))
    gains = {"proposed": jnp.float64(120.0), "previous": jnp.float64(50.0)}  # k_p, kd
    for index, name in enumerate(names):
        x = [gains["proposed"], gains["previous"], jnp.float64(20.0)]
        grad = [float(v) for v in vg(index, *x)[1]]
        for i in (index, 2):  # the method's own gain, the push magnitude
            h = FD_EPS * float(x[i])
            up, dn = list(x), list(x)
            up[i], dn[i] = x[i] + h, x[i] - h
            fd = (float(vg(index, *up)[0]) - float(vg(index, *dn)[0])) / (2 * h)
            assert np.isfinite(grad[i]) and abs(fd) > 0
            assert grad[i] == pytest.approx(fd, rel=GRAD_RTOL), (name, i)
        assert grad[1 - index] == 0.0  # the other method's gain is not read


# ---------------------------------------------------------------------- bad input

@pytest.mark.parametrize("name,value,msg", [
    ("robot.mass", 0.0, "must be > 0"), ("robot.mass", -1.0, "must be > 0"),
    ("robot.z0", 0.0, "must be > 0"), ("robot.sole_half", [0.05, 0.0], "must be > 0"),
    ("dt", 0.0, "must be > 0"), ("dt", float("nan"), "finite"),
    ("proposed.k_p", float("inf"), "finite"), ("push.duration", -0.1, ">= 0"),
    ("proposed.c", 1.5, "in [0, 1]"), ("initial.com_pos", [0.0, float("nan")], "finite"),
])
def test_bad_parameters_are_rejected_by_name(name, value, msg):
    with pytest.raises(ParameterError) as err:
        validate(set_by_name(P, name, value))
    assert f"'{name}'" in str(err.value) and msg in str(err.value)


def test_unknown_parameter_and_method(capsys):
    with pytest.raises(ParameterError, match="did you mean 'robot.mass'"):
        set_by_name(P, "robot.mas", 1.0)
    with pytest.raises(SystemExit):
        cli_main(["rollout", "--method", "newton"])
    assert "invalid choice: 'newton'" in capsys.readouterr().err
    assert cli_main(["rollout", "--set", "robot.z0=-1"]) == 2
    assert "'robot.z0' = -1: must be > 0" in capsys.readouterr().err


def test_cli_rollout_json(capsys):
    assert cli_main(["rollout", "--method", "proposed", "--magnitude", "20", "--duration", "0.1",
                     "--onset", "1.03", "--json"]) == 0  # the default horizon (SHORT)
    rec = json.loads(capsys.readouterr().out)
    for key in ("method", "fell", "fall_time", "steps", "impulse"):
        assert key in rec
    assert rec["method"] == "proposed" and rec["impulse"] == pytest.approx(2.0, rel=1e-5)


# ------------------------------------------------------- numerics of the hot path

# [ulp of the result] fastmath.atan2 against NumPy's float64 arctan2: the Cephes rational is
# exact to 2.6e-18, so only the dtype's rounding of ~10 operations remains
ATAN2_ULPS = 2.0


@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_fastmath_atan2_matches_numpy(dtype):
    from lipmjax.core import fastmath

    rng = np.random.default_rng(3)
    n = 100_000
    y = rng.normal(size=n) * 10.0 ** rng.uniform(-6, 3, n)
    x = rng.normal(size=n) * 10.0 ** rng.uniform(-6, 3, n)
    # axes, signed zeros, the 0.66 switch and the diagonal of the quadrant folding
    y = np.concatenate([y, [0.0, -0.0, 0.0, -0.0, 1.0, -1.0, 0.66, 1.0, -2.0]])
    x = np.concatenate([x, [0.0, 0.0, -0.0, -0.0, 0.0, 0.0, 1.0, 1.0, -2.0]])
    old = jax.config.read("jax_enable_x64")
    jax.config.update("jax_enable_x64", dtype == "float64")
    try:
        yd, xd = y.astype(dtype), x.astype(dtype)
        got = np.asarray(jax.jit(fastmath.atan2)(jnp.asarray(yd), jnp.asarray(xd)))
    finally:
        jax.config.update("jax_enable_x64", old)
    assert got.dtype == np.dtype(dtype)
    ref = np.arctan2(yd.astype(np.float64), xd.astype(np.float64))
    ulp = np.spacing(np.abs(ref).astype(dtype)).astype(np.float64)
    assert np.max(np.abs(got - ref) / np.maximum(ulp, np.finfo(dtype).tiny)) <= ATAN2_ULPS
    np.testing.assert_array_equal(np.signbit(got), np.signbit(ref))


def test_materialize_is_the_identity():
    """vec.materialize changes no value (NaN, infinities, signed zeros, the smallest normal
    number, ints) nor gradient. (Subnormals flush to zero, as in any XLA CPU arithmetic.)"""
    from lipmjax.core import vec

    x = jnp.array([1.5, -0.0, 0.0, jnp.inf, -jnp.inf, jnp.nan, 1.1754944e-38], jnp.float32)
    tree = (vec.Vec2(x, 2 * x), jnp.arange(7, dtype=jnp.int32))
    out = jax.jit(vec.materialize)(tree)
    for a, b in zip(jax.tree_util.tree_leaves(tree), jax.tree_util.tree_leaves(out)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
        assert a.dtype == b.dtype
    np.testing.assert_array_equal(np.signbit(np.asarray(out[0].x)), np.signbit(np.asarray(x)))
    g = jax.grad(lambda v: jnp.sum(vec.materialize(v) ** 2))(jnp.array([1.0, -2.0]))
    np.testing.assert_allclose(np.asarray(g), [2.0, -4.0])


def test_vec_arithmetic_is_componentwise():
    from lipmjax.core.vec import Vec2, Vec3, per_axis

    a, b = Vec2(1.0, 2.0), Vec2(3.0, -4.0)
    assert (a + b).array().tolist() == [4.0, -2.0]
    assert (2.0 * a - b / 2.0).array().tolist() == [0.5, 6.0]
    assert float(a.dot(b)) == -5.0 and float(b.norm_sq()) == 25.0
    assert (np.float32(2.0) * a).array().tolist() == [2.0, 4.0]  # NumPy scalars defer to Vec
    assert per_axis(lambda u, v, k: u * v + k, a, b, 1.0).array().tolist() == [4.0, -7.0]
    assert Vec3.of(jnp.arange(6.0).reshape(2, 3)).xy.array().tolist() == [[0.0, 1.0], [3.0, 4.0]]
    with pytest.raises(TypeError):
        a + Vec3(1.0, 2.0, 3.0)
    with pytest.raises(TypeError):
        a.dot(Vec3(1.0, 2.0, 3.0))  # zipping would silently drop z
    with pytest.raises(TypeError):
        Vec3(1.0, 2.0, 3.0).dot(a)
