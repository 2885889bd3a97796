"""The rigid-body MJX backend (lipmjax/backends/mjx/), with the previous method: the model, the IK, the
initial pose, standing and stepping in place, the measured ZMP, the swing clearance, MuJoCo C as
the reference (open-loop replay and the same controller closed-loop). The proposed method,
pushes, falls and diverging physics: tests/test_mjx_proposed.py; shared set-up and tolerances:
tests/mjx_common.py (one batched rollout of both methods)."""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from mjx_common import (  # noqa: F401  (the test_* names are collected here, for this method)
    IK_TOL,
    INIT_COM_TOL,
    MPARAMS,
    N_TICKS,
    REPLAY_TOL,
    ROWS,
    SMALL_PUSH,
    STANDING,
    UNPUSHED,
    mb,
    row,
    run,
    test_closed_loop_matches_mujoco_c,
    test_measured_zmp_in_support_polygon,
    test_stands_and_steps_in_place,
    test_swing_foot_clears_floor,
)
from mujoco import mjx

from lipmjax.backends.mjx.physics import step as clamp_aware_step
from lipmjax.core.controller import Method
from lipmjax.core.params import Params, as_arrays

pytestmark = pytest.mark.mjx


@pytest.fixture(scope="module")
def method():
    return Method.PREVIOUS


@pytest.fixture(scope="module")
def result(method):
    """The batch of tests/mjx_common.py (ROWS) with this file's method: (Outcome, MjxTrace)."""
    return run(method)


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
def test_init_places_com(result):
    """:func:`lipmjax.backends.mjx.init` as the batch ran it: the first tick's record is its state."""
    _, tr = row(result, UNPUSHED)
    com = [*tr.base.com_pos.array()[0], tr.com_z[0]]
    np.testing.assert_allclose(com, [0.0, 0.005, 0.26], atol=INIT_COM_TOL)
    np.testing.assert_allclose(tr.sole_low[0], 0.0, atol=1e-5)
    np.testing.assert_allclose(tr.sole_pos[0][:, :2], [[0, 0.042], [0, -0.042]], atol=1e-5)
    # the same physics state measured by MuJoCo C
    p = as_arrays(ROWS[UNPUSHED][1])
    mc = mb.c_model_for(p, MPARAMS)
    dc = mujoco.MjData(mc)
    dc.qpos[:], dc.qvel[:] = np.asarray(tr.qpos[0], float), np.asarray(tr.qvel[0], float)
    np.testing.assert_allclose(mb.measure_c(mc, dc).com_pos, com, atol=1e-6)


@pytest.mark.timeout(300)
def test_standing_replay_in_mujoco_c(result):
    """MJX's servo inputs replayed open-loop in MuJoCo C (mj_step, float64) give the same
    standing trajectory (oscillator as the regulator on both axes: no stepping)."""
    o, tr = row(result, STANDING)
    p = as_arrays(ROWS[STANDING][1])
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
def test_benchmark_open_loop_replay(result):
    """The MuJoCo C half of benchmarks/bench_mjx.py: its control vectors (servo inputs and the
    push on the torso, built from an MJX trace whose vectors are :class:`~lipmjax.core.vec.Vec2`)
    replayed by ``mujoco.rollout`` give the standing trajectory of the MJX row (as the host-loop
    replay above), and carry the pushed row's force on the torso's xfrc_applied."""
    from mujoco import rollout as c_rollout

    from benchmarks.bench_mjx import open_loop_controls

    _, tr = result
    p = as_arrays(ROWS[STANDING][1])
    mc = mb.c_model_for(p, MPARAMS)
    initial, control = open_loop_controls(mc, tr.ctrl, tr.base.force, tr.qpos[STANDING, 0],
                                          tr.qvel[STANDING, 0])
    s = MPARAMS.substeps
    assert control.shape == (len(ROWS), N_TICKS * s, mc.nu + 6 * mc.nbody)
    xfrc = control[..., mc.nu:].reshape(len(ROWS), N_TICKS, s, mc.nbody, 6)
    force = np.asarray(tr.base.force.array(), np.float64)  # (rows, ticks, 2)
    assert np.abs(force[SMALL_PUSH]).max() > 0.0
    np.testing.assert_array_equal(xfrc[..., mb.geometry().torso, :2],
                                  np.broadcast_to(force[:, :, None], xfrc[..., 0, :2].shape))
    spec = mujoco.mjtState.mjSTATE_CTRL | mujoco.mjtState.mjSTATE_XFRC_APPLIED
    with c_rollout.Rollout(nthread=1) as runner:
        states, _ = runner.rollout(mc, [mujoco.MjData(mc)], initial[None],
                                   control[STANDING:STANDING + 1], control_spec=spec)
    dc = mujoco.MjData(mc)
    full = mujoco.mjtState.mjSTATE_FULLPHYSICS
    err = 0.0
    for k in range(1, N_TICKS):  # states[0, j]: after physics step j + 1
        mujoco.mj_setState(mc, dc, states[0, k * s - 1], full)
        err = max(err, np.abs(dc.qpos[:3] - np.asarray(tr.qpos[STANDING, k, :3])).max())
    assert err < REPLAY_TOL


# [m] LEG_COLLISION's gap against MuJoCo's own geom distances: the capsule-box pairs are checked
# with CAPSULE_SPHERES spheres along the capsule, which miss at most 3.9 mm of its surface
# (lipmjax/backends/mjx/legs.py); outside this band the signs (touching or not) must agree.
LEG_GAP_TOL = 4e-3
# [m] Capsule-capsule gaps are exact (segment distance minus radii): float64 rounding only.
CAPSULE_GAP_TOL = 1e-9


@pytest.mark.timeout(120)
def test_leg_gap_against_mujoco():
    """The legs' signed gap (lipmjax.backends.mjx.legs) against ``mj_geomDistance`` over the same geom
    pairs, on random leg poses (a quarter of them interpenetrating): the capsule pairs to float
    rounding, the overall sign (collision or not) wherever MuJoCo's distance is farther than
    LEG_GAP_TOL from zero; and the JAX version equals the NumPy one."""
    from lipmjax.backends.mjx import legs

    m = mb.load_model()
    geo = mb.geometry()
    d = mujoco.MjData(m)
    caps, plates = geo.leg_capsules, geo.sole_plates
    pairs = [(caps[0, i], caps[1, j]) for i in range(2) for j in range(2)]
    pairs += [tuple(plates)] + [(plates[f], caps[1 - f, k]) for f in range(2) for k in range(2)]
    fromto = np.zeros(6)
    rng = np.random.default_rng(0)
    ref, ours, poses = [], [], []
    for _ in range(400):
        d.qpos[:] = 0.0
        d.qpos[2], d.qpos[3] = 0.27, 1.0
        d.qpos[7:] = np.tile([0.0, -0.5, 1.1, -0.6, 0.0], 2) + rng.uniform(-1, 1, 10) * np.tile(
            [0.8, 1.2, 1.2, 1.0, 0.8], 2)
        mujoco.mj_kinematics(m, d)
        xmat = d.geom_xmat.reshape(-1, 3, 3)
        dist = [mujoco.mj_geomDistance(m, d, int(a), int(b), 1.0, fromto) for a, b in pairs]
        p, q = legs._segment(d.geom_xpos[caps], xmat[caps], geo.leg_capsule_size[..., 1])
        for (i, j), expect in zip([(i, j) for i in range(2) for j in range(2)], dist[:4]):
            got = (legs.segment_distance(p[0, i], q[0, i], p[1, j], q[1, j])
                   - geo.leg_capsule_size[0, i, 0] - geo.leg_capsule_size[1, j, 0])
            assert got == pytest.approx(expect, abs=CAPSULE_GAP_TOL)
        ref.append(min(dist))
        ours.append(legs.leg_gap(geo, d.geom_xpos, xmat))
        poses.append((d.geom_xpos.copy(), xmat.copy()))
    ref, ours = np.array(ref), np.array(ours)
    assert 0.1 < np.mean(ref < 0) < 0.5  # both kinds of pose are tested
    clear = np.abs(ref) > LEG_GAP_TOL
    np.testing.assert_array_equal((ours < 0)[clear], (ref < 0)[clear])
    xpos, xmat = (np.stack(a) for a in zip(*poses[:16]))
    gap = jax.jit(jax.vmap(lambda x, r: legs.leg_gap(geo, x, r, jnp)))
    np.testing.assert_allclose(np.asarray(gap(jnp.asarray(xpos, jnp.float32),
                                              jnp.asarray(xmat, jnp.float32))),
                               ours[:16], atol=1e-5)


@pytest.mark.timeout(600)
def test_limits_option():
    """The limits option of MjxParams: off by default (no limited joint, unlimited efforts,
    LEG_COLLISION off); ``with_limits()`` writes the MJCF's ranges and the assumed effort limit
    into both the MJX and the MuJoCo C model, and the nominal pose is inside every range."""
    from lipmjax.backends.mjx.model import MIGHTY_TORQUE_MAX, model_for

    p = as_arrays(Params())
    off = mb.MjxParams()
    assert not off.joint_limits and np.all(np.isinf(off.torque_max)) and off.leg_margin == -np.inf
    on = off.with_limits()
    c_off, c_on = mb.c_model_for(p, off), mb.c_model_for(p, on)
    assert not c_off.jnt_limited.any() and c_on.jnt_limited[1:].all()
    np.testing.assert_array_equal(c_on.actuator_forcerange[:, 1], np.tile(MIGHTY_TORQUE_MAX, 2))
    m_on = model_for(p, as_arrays(on))
    assert m_on.jnt_limited[1:].all() and not model_for(p, as_arrays(off)).jnt_limited.any()
    np.testing.assert_allclose(np.asarray(m_on.actuator_forcerange), c_on.actuator_forcerange)
    q = np.asarray(jax.jit(mb.init)(p, as_arrays(off)).data.qpos[7:])
    lo, hi = c_on.jnt_range[1:, 0], c_on.jnt_range[1:, 1]
    assert np.all((q > lo) & (q < hi)), (q, lo, hi)


_SERVO_PENDULUM = """
<mujoco>
  <option timestep="0.002" integrator="implicitfast"/>
  <worldbody>
    <body>
      <joint name="j" type="hinge" axis="0 1 0"/>
      <geom type="capsule" fromto="0 0 0 0 0 -0.3" size="0.02" mass="1"/>
    </body>
  </worldbody>
  <actuator>
    <position joint="j" kp="200" kv="20" forcelimited="true" forcerange="-{tau} {tau}"/>
  </actuator>
</mujoco>
"""


@pytest.mark.parametrize("tau", [0.5, 1e6])
def test_saturated_servo_integrates_as_in_mujoco_c(tau):
    """A position servo driven far from its target holds its effort limit: MuJoCo C's
    implicitfast step then drops the servo's kv from the velocity derivative (its force no
    longer depends on the velocity); lipmjax.s MJX step (physics.step) does the same, where
    MJX's own step keeps damping the joint. Unsaturated (tau 1e6) all three agree."""
    c = mujoco.MjModel.from_xml_string(_SERVO_PENDULUM.format(tau=tau))
    cd = mujoco.MjData(c)
    cd.ctrl[:] = 1.5
    m = mjx.put_model(c, impl="jax")
    d = mjx.put_data(c, cd)
    ours = jax.jit(lambda d: jax.lax.fori_loop(0, 150, lambda _, x: clamp_aware_step(m, x), d))(d)
    theirs = jax.jit(lambda d: jax.lax.fori_loop(0, 150, lambda _, x: mjx.step(m, x), d))(d)
    for _ in range(150):
        mujoco.mj_step(c, cd)
    saturated = abs(cd.actuator_force[0]) >= tau
    assert saturated == (tau < 1)
    np.testing.assert_allclose(float(ours.qpos[0]), cd.qpos[0], rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(float(ours.qvel[0]), cd.qvel[0], rtol=1e-4, atol=1e-4)
    gap = abs(float(theirs.qvel[0]) - cd.qvel[0])
    assert (gap > 0.05) if saturated else (gap < 1e-4), gap
    if not saturated:  # nothing clamped: MJX's own step, bit for bit
        for a, b in zip(jax.tree_util.tree_leaves(ours), jax.tree_util.tree_leaves(theirs)):
            np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def test_solver_iterations_and_leg_mass_options():
    """MjxParams' static model options reach the MuJoCo C and the MJX model alike: the Newton
    solver's iterations, and the legs' mass moved into the torso with the whole body's mass
    and standing COM kept (computed here from MuJoCo's own subtree COM); a scale outside
    (0, 1] is refused, naming the field."""
    from lipmjax.backends.mjx.model import LEG_BODIES, model_for

    p = as_arrays(Params())
    base = mb.MjxParams()
    solver = base.replace(solver_iterations=12, ls_iterations=10)
    c = mb.c_model_for(p, solver)
    assert (c.opt.iterations, c.opt.ls_iterations) == (12, 10)
    m = model_for(p, as_arrays(solver))
    assert (int(m.opt.iterations), int(m.opt.ls_iterations)) == (12, 10)
    assert mb.c_model_for(p, base).opt.iterations == 4  # the MJCF's
    light = base.replace(leg_mass_scale=0.1)
    c0, c1 = mb.c_model_for(p, base), mb.c_model_for(p, light)
    legs = [mujoco.mj_name2id(c0, mujoco.mjtObj.mjOBJ_BODY, n) for n in LEG_BODIES]
    np.testing.assert_allclose(c1.body_mass[legs], 0.1 * c0.body_mass[legs])
    assert c1.body_mass.sum() == pytest.approx(c0.body_mass.sum(), rel=1e-12)
    coms = []
    for model in (c0, c1):
        d = mujoco.MjData(model)
        mujoco.mj_forward(model, d)
        coms.append(d.subtree_com[1].copy())
    np.testing.assert_allclose(coms[1], coms[0], atol=1e-12)
    np.testing.assert_allclose(np.asarray(model_for(p, as_arrays(light)).body_mass),
                               c1.body_mass, rtol=1e-6)
    with pytest.raises(ValueError, match="leg_mass_scale = 0.0: must be in"):
        mb.c_model_for(p, base.replace(leg_mass_scale=0.0))
    with pytest.raises(ValueError, match="solver_iterations = 0: must be an integer >= 1"):
        mb.c_model_for(p, base.replace(solver_iterations=0))


@pytest.mark.timeout(60)
def test_leg_collision_criterion():
    """LEG_COLLISION fires when the legs' gap is below ``leg_margin`` (after the other criteria),
    and not at the default margin (-inf: off)."""
    from lipmjax.core.outcome import Criterion

    meas = mb.Measured(com_pos=np.zeros(3), com_vel=np.zeros(3),
                       torso_pos=np.array([0.0, 0.0, 0.27]), tilt=np.array(0.0),
                       sole_pos=np.zeros((2, 3)), sole_low=np.zeros(2),
                       body_low=np.array(0.06), leg_gap=np.array(-1e-3))
    off, on = mb.MjxParams(), mb.MjxParams().with_limits()
    finite = np.array(True)
    assert int(mb.fall_check(meas, finite, off)) == Criterion.NONE
    assert int(mb.fall_check(meas, finite, on)) == Criterion.LEG_COLLISION
    apart = meas.replace(leg_gap=np.array(1e-3))
    assert int(mb.fall_check(apart, finite, on)) == Criterion.NONE
    low = meas.replace(body_low=np.array(-1e-3))
    assert int(mb.fall_check(low, finite, on)) == Criterion.BODY_CONTACT


ONE_PROGRAM_SWEEP = """
[sweep]
name = "one_program"
methods = ["previous", "proposed"]
horizon = 3.0
output = "unused"
chunk_size = 8

[axes]
magnitude = { start = 0.0, stop = 60.0, num = 4 }
duration = [0.1]
onset = [2.0, 2.3]
direction = ["toward_swing"]
"landing.target" = ["icp", "regulator_zmp"]

[plot]
formats = []
"""


@pytest.mark.timeout(600)
def test_one_program_sweep_equals_one_program_per_method(tmp_path, monkeypatch):
    """The sweep runner's one-program path, which rigid-body sweeps take (``Backend.one_program``:
    every method through one compiled chunk function, the method a traced index), exercised on
    the point-mass backend (an MJX program compiles for minutes here): the same table as a
    program per method (labels equal, metrics to float rounding of a different program), and
    the second method compiles nothing."""
    import dataclasses
    import json

    import pandas as pd

    from lipmjax import backends
    from lipmjax.app.cli import main as cli_main

    cfg = tmp_path / "one.toml"
    cfg.write_text(ONE_PROGRAM_SWEEP)
    runs = {}
    for one_program in (False, True):
        spec = dataclasses.replace(backends.BACKENDS["point_mass"], one_program=one_program)
        monkeypatch.setitem(backends.BACKENDS, "point_mass", spec)
        out = tmp_path / f"out_{one_program}"
        assert cli_main(["sweep", str(cfg), "--out", str(out), "--no-progress"]) == 0
        runs[one_program] = (pd.read_parquet(out / "results.parquet"),
                             json.loads((out / "manifest.json").read_text()))
    (per, _), (one, manifest) = runs[False], runs[True]
    assert manifest["compile_s"]["previous"] > 0 and manifest["compile_s"]["proposed"] == 0
    assert 0 < per["fell"].mean() < 1
    pd.testing.assert_series_equal(one["fell"], per["fell"])
    pd.testing.assert_series_equal(one["steps"], per["steps"])
    numeric = [c for c in per.columns if per[c].dtype.kind == "f"]
    pd.testing.assert_frame_equal(one[numeric], per[numeric], rtol=1e-5, atol=1e-6)
    # `lipmjax replay` (and the explorer's click, the same replay_row) of a one-program sweep
    # passes the method's index to the shared program: each method's row, a fall and a
    # recovery where the methods differ, replays bit for bit, trace included
    import contextlib
    import io

    out = tmp_path / "out_True"
    differ = one.groupby("scenario")["fell"].nunique()
    scenario = int(differ[differ > 1].index[0]) if (differ > 1).any() else int(one["scenario"][0])
    for method in ("previous", "proposed"):
        buf = io.StringIO()
        with contextlib.redirect_stdout(buf):
            rc = cli_main(["replay", str(out), "--json", "--where", f"method={method}",
                           f"scenario={scenario}", "replica=0"])
        record = json.loads(buf.getvalue())
        stored = one[(one["method"] == method) & (one["scenario"] == scenario)].iloc[0]
        assert rc == 0 and record["equal"], record
        assert record["outcome"]["fell"] == bool(stored["fell"])


@pytest.mark.timeout(60)
def test_sweep_limits_key_is_for_the_rigid_body_only(tmp_path):
    """``sweep.limits`` (the robot's limits in a rigid-body sweep) is refused, naming the fix,
    for the point-mass backend; accepted for MJX."""
    from lipmjax.scenarios.config import ConfigError, load_config

    cfg = tmp_path / "one.toml"
    cfg.write_text(ONE_PROGRAM_SWEEP)
    assert load_config(cfg, {"sweep.backend": "mjx", "sweep.limits": True}).sweep.limits
    with pytest.raises(ConfigError, match="limits = true: backend 'point_mass' models no robot limits"):
        load_config(cfg, {"sweep.limits": True})


@pytest.mark.timeout(60)
def test_sweep_push_estimate_reaches_the_rigid_controller(tmp_path):
    """``sweep.push_estimate`` turns on the rigid controller's push estimator (alone or with the
    limits), changes the results' hash only when on, and is refused for the point mass."""
    from lipmjax import backends
    from lipmjax.scenarios.config import ConfigError, load_config

    cfg = tmp_path / "one.toml"
    cfg.write_text(ONE_PROGRAM_SWEEP)
    spec = backends.get("mjx")
    plain = load_config(cfg, {"sweep.backend": "mjx"})
    est = load_config(cfg, {"sweep.backend": "mjx", "sweep.push_estimate": True})
    both = load_config(cfg, {"sweep.backend": "mjx", "sweep.push_estimate": True,
                             "sweep.limits": True})
    assert spec.sweep_params(plain.sweep) is None
    assert spec.sweep_params(est.sweep).push_estimate
    assert not spec.sweep_params(est.sweep).joint_limits
    assert spec.sweep_params(both.sweep).push_estimate and spec.sweep_params(both.sweep).joint_limits
    assert plain.hash() != est.hash()
    # the sweep's chunks and a replay's recorded rollout pass the same robot to the rollout
    from lipmjax.sweep.program import rollout_extra

    assert rollout_extra(plain, True) == (True,)
    record, own = rollout_extra(both, True)
    assert record is True and own.push_estimate and own.joint_limits
    assert rollout_extra(est)[0] is False and rollout_extra(est)[1].push_estimate
    from lipmjax.sweep.report import map_columns, map_title

    assert map_title(plain).endswith("(sweep 'one_program', rigid-body model (MJX))")
    assert map_title(both).endswith("rigid-body model (MJX), robot's limits on, push estimator on)")
    assert "landing.target" in map_columns(plain, [])  # a one-valued rule is named in captions
    with pytest.raises(ConfigError, match="sweep: push_estimate = true: backend 'point_mass' has no push") as err:
        load_config(cfg, {"sweep.push_estimate": True})
    assert "{'name'" not in str(err.value)  # a section's check names its keys, no dump of the table


@pytest.mark.timeout(60)
def test_default_compilation_cache_respects_the_users_choice(tmp_path, monkeypatch):
    """Rigid-body sweeps turn the persistent compilation cache on in the default folder
    (``$XDG_CACHE_HOME/lipmjax/jax``) only where the user chose nothing: a folder set in
    ``JAX_COMPILATION_CACHE_DIR`` is kept, the empty string keeps the cache off."""
    from lipmjax.runtime import export_cache

    before = jax.config.jax_compilation_cache_dir
    try:
        monkeypatch.setenv("JAX_COMPILATION_CACHE_DIR", str(tmp_path / "mine"))
        assert export_cache.use_default_cache() == str(tmp_path / "mine")
        assert jax.config.jax_compilation_cache_dir == before
        monkeypatch.setenv("JAX_COMPILATION_CACHE_DIR", "")
        assert export_cache.use_default_cache() is None
        assert jax.config.jax_compilation_cache_dir == before
        monkeypatch.delenv("JAX_COMPILATION_CACHE_DIR")
        monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
        jax.config.update("jax_compilation_cache_dir", None)
        expect = str(tmp_path / "xdg" / "lipmjax" / "jax")
        assert export_cache.use_default_cache() == expect
        assert jax.config.jax_compilation_cache_dir == expect
    finally:
        jax.config.update("jax_compilation_cache_dir", before)


@pytest.mark.timeout(60)
def test_cells_table_from_before_leg_collision_still_reads():
    """A cells table saved before Criterion.LEG_COLLISION existed (no ``fell_leg_collision``
    count, e.g. an earlier rigid-body sweep) still becomes rows for ``lipmjax gap``: the
    missing count reads as 0, the labels and criteria come from the others."""
    import pandas as pd

    from lipmjax.sweep.report import cells_as_rows

    old = pd.DataFrame({"n": [2, 2, 2], "no_fall": [2, 1, 0], "fell_com_reach": [0, 0, 0],
                        "fell_foot_overlap": [0, 0, 0], "fell_torso_low": [0, 0, 2],
                        "fell_tilt": [0, 1, 0], "fell_body_contact": [0, 0, 0],
                        "fell_diverged": [0, 0, 0]})
    rows = cells_as_rows(old)
    assert rows["fell"].tolist() == [False, True, True]
    assert rows["criterion"].tolist() == ["none", "tilt", "torso_low"]


@pytest.mark.timeout(60)
def test_rigid_body_sweep_refuses_the_point_mass_plant_terms(tmp_path):
    """The point mass's optional plant terms (``params.plant``) mean nothing to the rigid body
    (``Backend.ignores``): set in ``[params]``, swept as an axis or varied as a sensitivity
    gain in an MJX sweep, they are refused naming the leaf, the value and the fix; the same
    sweep on the point mass takes them."""
    from lipmjax.scenarios.config import ConfigError, load_config

    cfg = tmp_path / "one.toml"
    cfg.write_text(ONE_PROGRAM_SWEEP)
    mjx = {"sweep.backend": "mjx"}
    for sets, where in (({"params.plant.obs_tau": 0.2}, r"params.plant.obs_tau = 0.2"),
                        ({"axes.plant.zmp_tau": [0.0, 0.02]}, r"axes.plant.zmp_tau = \[0.0, 0.02\]"),
                        ({"sensitivity.gains": {"plant.push_height": [0.05]}},
                         r"sensitivity.gains.plant.push_height = \[0.05\]")):
        with pytest.raises(ConfigError, match=where + ": backend 'mjx' does not model the "
                           "'plant' section.*sweep.backend = 'point_mass'"):
            load_config(cfg, {**mjx, **sets})
        load_config(cfg, sets)  # the point mass models them
    assert load_config(cfg, mjx).sweep.backend == "mjx"
