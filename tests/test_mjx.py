"""The rigid-body MJX backend (lipmjax/mjx/): the model, the IK, standing and stepping
in place with both methods, the measured ZMP, the swing clearance, MuJoCo C as the reference
(open-loop replay and the same controller closed-loop), vmap, falls and the frozen, NaN-free
state after a fall.

Every test has a timeout: vmapped MJX on JAX 0.10.2 CPU can deadlock at large batch
(docs/mjx.md); batches here are <= 8 scenarios and horizons <= 2 s. The XLA flag that
avoids the deadlock is set below in case this module initialises JAX.
"""

from __future__ import annotations

import functools

from lipmjax.xla_flags import MJX_CPU_DEADLOCK_FLAG, add_xla_flag

add_xla_flag(MJX_CPU_DEADLOCK_FLAG)

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from lipmjax import support  # noqa: E402
from lipmjax.controller import Method  # noqa: E402
from lipmjax.outcome import Criterion  # noqa: E402
from lipmjax.params import Params, as_arrays  # noqa: E402
from lipmjax.vec import Vec2  # noqa: E402

mb = pytest.importorskip("lipmjax.mjx")

pytestmark = pytest.mark.mjx

N_TICKS = 200  # 2 s at dt = 0.01 s (the longest horizon of these tests)

# --- tolerances (each with where its error comes from) ---
# [m] IK round trip through MuJoCo C kinematics: float32 trigonometry on lengths ~0.3 m.
IK_TOL = 2e-5
# [m] COM height after init vs z0: eight fixed-point corrections (lipmjax.mjx.rollout._INIT_ITERS),
# each shrinking the error about 5x in z from an initial guess 2 cm off.
INIT_COM_TOL = 1e-4
# [m] Measured ZMP outside the hull of the soles that carry load: the corner spheres
# (radius 5 mm) roll by r sin(foot tilt) (< 0.3 mm at the foot tilts seen), and the sole
# positions are sampled at the tick start while the ZMP is averaged over the tick.
ZMP_PHYS_TOL = 1e-3
# [m] Measured ZMP outside the controller's support region (its grounded reference soles):
# as above, plus the real soles' drift from the references (< 1 mm over 2 s).
ZMP_REGION_TOL = 2e-3
# [-] Fraction of ticks on which the measured ZMP must lie in the controller's support region
# (within ZMP_REGION_TOL). The rest: the previous method lifts the new swing foot in the tick
# the *desired* ZMP enters the pivot sole, while the real ZMP is still on its way and the
# lifting foot still carries load for a tick or two (docs/mjx.md, "Known gaps").
ZMP_REGION_FRACTION = 0.97
# [m] Swing clearance: from the second step on, the lowest sole corner of the swing foot must
# rise at least this high (references rise to about h = 0.025 m; the servo lag takes off
# 1-3 mm; the first step of the previous method is lower by eq. (16)'s |p_Z| / r).
MIN_CLEARANCE = 0.015
# [m] Every step's real peak sole height is within this of the reference's (servo lag).
CLEARANCE_LAG = 4e-3
# [rad] Torso tilt while stepping in place (observed < 0.01 rad).
MAX_TILT = np.deg2rad(2.0)
# [m] Open-loop replay of MJX's servo inputs in MuJoCo C, standing: float32 vs float64 physics
# (docs/mjx.md: about 1 mm over 2 s for a standing probe robot; here 0.5 um).
REPLAY_TOL = 1e-3
# [m] Same controller closed-loop on MJX and on MuJoCo C, stepping: float32 vs float64; the
# feedback keeps the difference from growing (observed < 0.3 mm over 2 s).
CLOSED_LOOP_TOL = 2e-3
# [ticks] Touchdown times of the two closed loops (observed to differ by at most 1 tick).
TOUCHDOWN_TICKS = 2


_rollout = jax.jit(mb.rollout, static_argnums=(1, 2, 3))


def _params(**push) -> Params:
    p = Params()
    if push:
        p = p.replace(push=p.push.replace(**push))
    return as_arrays(p)


MPARAMS = as_arrays(mb.MjxParams())


def _all_finite(tree) -> bool:
    floats = [x for x in jax.tree_util.tree_leaves(tree) if jnp.issubdtype(x.dtype, jnp.floating)]
    return all(bool(jnp.all(jnp.isfinite(x))) for x in floats)


@pytest.fixture(scope="module")
def stepping():
    """2 s of stepping in place without a push, both methods, with traces (host arrays)."""
    out = {}
    for method in Method:
        _, o, tr = _rollout(_params(), method, N_TICKS, True, MPARAMS)
        out[method] = jax.tree_util.tree_map(np.asarray, (o, tr))
    return out


@pytest.mark.timeout(60)
def test_model_numbers():
    """The MJCF is mighty per docs/paper.md ("Numbers for mighty"): masses, link lengths, hips, soles."""
    m = mb.load_model()
    geo = mb.geometry()
    assert m.body_mass.sum() == pytest.approx(5.531, abs=1e-9)
    assert m.body_mass[geo.torso] == pytest.approx(2.245 + 2 * 0.426)
    body = functools.partial(mujoco.mj_name2id, m, mujoco.mjtObj.mjOBJ_BODY)
    leg = [body(n) for n in ("l_thigh", "l_shank", "l_foot")]
    assert m.body_mass[leg].sum() == pytest.approx(1.217)
    lengths = (geo.thigh, geo.shank, geo.ankle_h, geo.hip_y)
    assert lengths == pytest.approx((0.141, 0.113, 0.058, 0.028))
    assert geo.sole_half == pytest.approx(np.asarray(Params().robot.sole_half))
    assert geo.sole_dx == pytest.approx(0.0069)  # x in [-0.0426, 0.0564] m about the ankle
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert m.opt.solver == mujoco.mjtSolver.mjSOL_NEWTON
    assert m.opt.iterations >= 2 and m.opt.ls_iterations >= 4
    assert m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_EULERDAMP
    assert np.all(m.geom_contype == 0) and np.all(m.geom_conaffinity == 0)
    assert m.npair == 8  # 4 corner spheres per sole vs the floor, nothing else


@pytest.mark.timeout(120)
def test_leg_ik_round_trip():
    """IK targets reached through MuJoCo C forward kinematics, soles flat."""
    geo = mb.geometry()
    m = mb.load_model()
    d = mujoco.MjData(m)
    sole_body = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, n) for n in ("l_foot", "r_foot")]
    rng = np.random.default_rng(0)
    ik = jax.jit(lambda t, f: mb.joint_targets(t, f, geo))
    for _ in range(20):
        torso = np.array([0.0, 0.0, 0.27]) + rng.uniform([-0.03, -0.03, -0.03], [0.03, 0.03, 0.01])
        feet = np.array([[0.0, 0.042, 0.0], [0.0, -0.042, 0.0]])
        feet += rng.uniform([-0.06, -0.02, 0.0], [0.06, 0.03, 0.03], size=(2, 3))
        q = np.asarray(ik(jnp.asarray(torso, jnp.float32), jnp.asarray(feet, jnp.float32)))
        d.qpos[:] = np.concatenate([torso, [1, 0, 0, 0], q])
        mujoco.mj_kinematics(m, d)
        for i, b in enumerate(sole_body):
            sole = d.xpos[b] + d.xmat[b].reshape(3, 3) @ np.array([geo.sole_dx, 0, -geo.ankle_h])
            np.testing.assert_allclose(sole, feet[i], atol=IK_TOL)
            np.testing.assert_allclose(d.xmat[b].reshape(3, 3), np.eye(3), atol=1e-4)


@pytest.mark.timeout(300)
@pytest.mark.parametrize("method", list(Method), ids=lambda m: m.name.lower())
def test_stands_and_steps_in_place(stepping, method):
    """No push: no fall, the robot steps (as often as the point-mass model, 4-5 in 2 s), the
    torso stays upright."""
    o, tr = stepping[method]
    assert not o.fell and o.criterion == Criterion.NONE
    assert o.steps >= 3
    assert np.all(tr.tilt < MAX_TILT)
    assert np.all(np.isfinite(tr.qpos)) and np.all(np.isfinite(tr.zmp_meas.array()))


@pytest.mark.timeout(300)
@pytest.mark.parametrize("method", list(Method), ids=lambda m: m.name.lower())
def test_measured_zmp_in_support_polygon(stepping, method):
    """The measured ZMP (centre of pressure of the sole contact forces) lies in the hull of
    the loaded real soles, and in the controller's support region."""
    _, tr = stepping[method]
    loaded = tr.foot_force > 1.0  # [N]
    touching = loaded.any(-1)
    half = jnp.asarray(Params().robot.sole_half, jnp.float32)

    def phys_region(sole_pos, ld):
        a = jnp.where(ld[0], sole_pos[0, :2], sole_pos[1, :2])
        b = jnp.where(ld[1], sole_pos[1, :2], a)
        return support.SupportRegion(c_a=Vec2.of(a), c_b=Vec2.of(b), sole_half=Vec2.of(half))

    phys = jax.vmap(mb.support_margin)(jax.vmap(phys_region)(tr.sole_pos, loaded), tr.zmp_meas)
    ctrl = jax.vmap(mb.support_margin)(tr.base.command.region, tr.zmp_meas)
    assert touching.all()
    assert np.min(np.asarray(phys)) > -ZMP_PHYS_TOL
    assert np.mean(np.asarray(ctrl) > -ZMP_REGION_TOL) >= ZMP_REGION_FRACTION


@pytest.mark.timeout(300)
@pytest.mark.parametrize("method", list(Method), ids=lambda m: m.name.lower())
def test_swing_foot_clears_floor(stepping, method):
    """The real swing sole (lowest corner) follows the reference's lift: every step within
    CLEARANCE_LAG of the reference's peak, and above MIN_CLEARANCE from the second step on."""
    _, tr = stepping[method]
    td = np.flatnonzero(tr.base.command.touchdown)
    assert len(td) >= 3
    starts = np.concatenate([[0], td[:-1] + 1])
    for i, (a, b) in enumerate(zip(starts, td)):  # each swing ends with a touchdown
        swing = 1 - tr.base.pivot[b]
        real, ref = tr.sole_low[a:b + 1, swing].max(), tr.base.foot_pos[a:b + 1, swing, 2].max()
        assert real > ref - CLEARANCE_LAG, (a, b, real, ref)
        assert i == 0 or real > MIN_CLEARANCE, (a, b, real)


@pytest.mark.timeout(300)
def test_standing_replay_in_mujoco_c():
    """MJX's servo inputs replayed open-loop in MuJoCo C (mj_step, float64) give the same
    standing trajectory (oscillator as the regulator on both axes: no stepping)."""
    p = as_arrays(Params().replace(oscillator=Params().oscillator.replace(rho=np.zeros(2))))
    _, o, tr = _rollout(p, Method.PREVIOUS, N_TICKS, True, MPARAMS)
    assert not o.fell and o.steps == 0
    mc = mb.c_model_for(p, MPARAMS)
    dc = mujoco.MjData(mc)
    dc.qpos[:], dc.qvel[:] = np.asarray(tr.qpos[0], float), np.asarray(tr.qvel[0], float)
    torso = mb.geometry().torso
    err = 0.0
    for k in range(N_TICKS):
        err = max(err, np.abs(dc.qpos[:3] - np.asarray(tr.qpos[k, :3])).max())
        dc.xfrc_applied[torso, :2] = np.asarray(tr.base.force.array()[k], float)
        for ctrl in np.asarray(tr.ctrl[k], float):
            dc.ctrl[:] = ctrl
            mujoco.mj_step(mc, dc)
    assert err < REPLAY_TOL


@pytest.mark.timeout(300)
@pytest.mark.parametrize("method", list(Method), ids=lambda m: m.name.lower())
def test_closed_loop_matches_mujoco_c(stepping, method):
    """The same controller closed-loop on MuJoCo C physics: same labels, same steps at the
    same ticks, COM within CLOSED_LOOP_TOL."""
    o, tr = stepping[method]
    _, oc, trc = mb.rollout_c(_params(), method, N_TICKS, MPARAMS)
    assert bool(oc.fell) == bool(o.fell) and int(oc.criterion) == int(o.criterion)
    assert int(oc.steps) == int(o.steps)
    td, tdc = np.flatnonzero(tr.base.command.touchdown), np.flatnonzero(trc.base.command.touchdown)
    assert np.abs(td - tdc).max() <= TOUCHDOWN_TICKS
    assert np.abs((tr.base.com_pos - trc.base.com_pos).array()).max() < CLOSED_LOOP_TOL

