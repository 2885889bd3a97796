"""The MJX backend's rollout: ``init`` / ``step`` / ``rollout`` / ``finish`` with the
point-mass backend's signatures (:mod:`lipmjax.backends.point_mass`; ``mparams`` an optional last
argument), the two halves of a tick (:func:`plan` before the physics, :func:`complete_tick`
after it) and :func:`rollout_c`, the same controller closed-loop on MuJoCo C physics."""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from lipmjax import methods as methods_lib
from lipmjax.backends.mjx.ik import joint_targets, pose_com, pose_qpos, servo_inputs, torso_target
from lipmjax.backends.mjx.model import MjxParams, c_model_for, geometry, model_for
from lipmjax.backends.mjx.observer import (
    controller_input,
    desired_com,
    estimate_push,
    measure,
    measure_c,
)
from lipmjax.backends.mjx.outcome import fall_check
from lipmjax.backends.mjx.physics import measured_zmp, physics, physics_batch, physics_c
from lipmjax.backends.mjx.state import Measured, MjxState
from lipmjax.backends.point_mass import Trace
from lipmjax.core import dynamics, oscillator, push, stepping, support
from lipmjax.core import outcome as outcome_lib
from lipmjax.core.controller import Command, Feet, control, nominal_feet
from lipmjax.core.outcome import Outcome
from lipmjax.core.params import Params
from lipmjax.core.stepping import MethodLike
from lipmjax.core.struct import Struct, pytree_dataclass
from lipmjax.core.vec import Vec2

# Fixed-point corrections of the initial pelvis position (the COM error shrinks about 3x per
# correction in x, 5x in z; 8 leave < 1e-6 m of an initial 2 cm).
_INIT_ITERS = 8

# [s] Step of the finite difference that maps an initial COM velocity to joint velocities:
# 1 mm of pelvis motion per m/s, small against the IK's curvature (the joint angles are smooth
# over centimetres) and large against float32 rounding of the joint angles (1e-7 rad).
_INIT_VEL_EPS = 1e-3


@pytree_dataclass
class Plan(Struct):
    """Everything one tick decides before the physics (:func:`plan`).

    Attributes:
      feet: the controller's feet at the end of the tick (the foot references).
      command: the controller's :class:`~lipmjax.core.controller.Command`.
      com_des, vel_des: (2,) [m], [m/s] the reference model at the end of the tick.
      com_offset: (3,) [m] COM minus pelvis of the desired configuration.
      ctrl: (10,) [rad] joint references at the end of the tick.
      ctrl_seq: (substeps, 10) [rad] servo inputs of each physics step of the tick.
      push_dir: (2,) [-] push direction; force: (2,) [N] world, the push of the tick.
    """

    feet: Feet
    command: Command
    com_des: jnp.ndarray
    vel_des: jnp.ndarray
    com_offset: jnp.ndarray
    ctrl: jnp.ndarray
    ctrl_seq: jnp.ndarray
    push_dir: jnp.ndarray
    force: jnp.ndarray


@pytree_dataclass
class MjxTrace(Struct):
    """Per-tick record (``record=True``); leading axis time. The point-mass backend's
    :class:`lipmjax.backends.point_mass.Trace` of the tick (``base``; its COM is the measured COM, its feet
    the controller's foot references) plus what only the rigid model has.

    Attributes:
      base: the :class:`~lipmjax.backends.point_mass.Trace` fields (t, com_pos, com_vel, foot_pos,
        command, pivot, force, fell) as the point-mass backend records them.
      zmp_meas: Vec2 [m] world, measured ZMP over the tick (centre of pressure).
      foot_force: (2,) [N] normal force on each sole (left, right), averaged over the tick.
      com_des: Vec2 [m] world, desired COM at the end of the tick (reference model).
      com_z: () [m] measured COM height at the start of the tick.
      sole_pos: (2, 3) [m] world, real sole centres at the start of the tick.
      sole_low: (2,) [m] lowest sole corner of each foot at the start of the tick.
      tilt: () [rad] torso tilt at the start of the tick.
      ctrl: (substeps, 10) [rad] servo inputs of each physics step of the tick.
      qpos: (17,), qvel: (16,) physics state at the start of the tick (for replay in C).
    """

    base: Trace
    zmp_meas: Vec2
    foot_force: jnp.ndarray
    com_des: Vec2
    com_z: jnp.ndarray
    sole_pos: jnp.ndarray
    sole_low: jnp.ndarray
    tilt: jnp.ndarray
    ctrl: jnp.ndarray
    qpos: jnp.ndarray
    qvel: jnp.ndarray


# ---------------------------------------------------------------------------------------
# init / plan / finish / step / rollout


def init(params: Params, mparams: MjxParams = MjxParams()) -> MjxState:
    """Both soles flat at their nominal positions (0, +-foot_y) on the floor, the pelvis
    upright, the COM at (``initial.com_pos``, z0) (fixed-point corrections of the pelvis
    through MJX kinematics), the initial COM velocity given to the pelvis with the feet held
    still (joint velocities by finite-difference IK); servo references = the joint angles."""
    m = model_for(params, mparams)
    geo = geometry()
    com_xy = jnp.asarray(params.initial.com_pos)
    dtype = com_xy.dtype
    feet = nominal_feet(params, dtype)
    com3 = jnp.concatenate([com_xy, jnp.asarray(params.robot.z0, dtype)[None]])
    d = mjx.make_data(m)

    def pose(torso):
        q = joint_targets(torso, feet.foot_pos, geo)
        return q, pose_qpos(torso, q)

    torso = com3 + jnp.array([0.0, 0.0, 0.02], dtype)
    # a loop, not unrolled: one traced kinematics pass instead of _INIT_ITERS (this alone was a
    # third of an MJX rollout's compile time on a CPU)
    torso = jax.lax.fori_loop(
        0, _INIT_ITERS, lambda _, t: t + (com3 - pose_com(m, d, pose(t)[1])), torso)
    q, qpos = pose(torso)
    vel = jnp.concatenate([jnp.asarray(params.initial.com_vel, dtype), jnp.zeros(1, dtype)])
    q_dot = (pose(torso + vel * _INIT_VEL_EPS)[0] - q) / _INIT_VEL_EPS
    qvel = jnp.concatenate([vel, jnp.zeros(3, dtype), q_dot])
    return start_state(params, *measure(m, d.replace(qpos=qpos, qvel=qvel, ctrl=q)))


def start_state(params: Params, data: mjx.Data, meas: Measured) -> MjxState:
    """The :class:`MjxState` at tick 0 of a physics state ``data`` (the pelvis upright at
    ``qpos[:3]``, the servo references ``ctrl`` = the joint angles ``qpos[7:]``) and its
    :class:`Measured`: the reference model on the measured COM, the controller's feet nominal,
    no outcome yet. :func:`init` builds ``data`` from ``params``; :func:`rollout_c` can start
    from a state recorded by an MJX rollout instead (``MjxTrace.qpos[0]``, ``qvel[0]``)."""
    dtype = meas.com_pos.dtype
    return MjxState(
        data=data, meas=meas, com_des=meas.com_pos[:2], vel_des=meas.com_vel[:2],
        ctrl=data.qpos[7:], com_offset=meas.com_pos - data.qpos[:3],
        feet=nominal_feet(params, dtype), zmp=meas.com_pos[:2],
        push_dir=push.fixed_direction(params.push).array().astype(dtype),
        tick=jnp.array(0, jnp.int32),
        outcome=outcome_lib.init_outcome(dtype), force_est=jnp.zeros(2, dtype))


def plan(params: Params, state: MjxState, method: MethodLike, mparams: MjxParams = MjxParams()) -> Plan:
    """Everything a tick decides before the physics: observe -> controller -> desired COM ->
    pelvis target -> IK -> servo inputs; and the push. Uses only ``state.meas`` of the
    physics state (``state.data`` serves as scratch space for the kinematics of the desired
    pose)."""
    m = model_for(params, mparams)
    robot, dt = params.robot, params.dt

    # observe; the controller (on the observed COM); the desired COM
    com_obs, vel_obs, com_in, vel_in = controller_input(params, state, mparams)
    feet, cmd = control(params, method, Vec2.of(com_in), Vec2.of(vel_in), state.feet)
    com_des, vel_des = desired_com(com_obs, vel_obs, cmd.zmp.array(), params,
                                   state.force_est if mparams.push_estimate else None)

    # pelvis target, leg IK to the controller's feet, servo inputs
    torso = torso_target(com_des, state.com_offset, robot.z0)
    ctrl = joint_targets(torso, feet.foot_pos, geometry())
    com_offset = pose_com(m, state.data, pose_qpos(torso, ctrl)) - torso
    ctrl_seq = servo_inputs(state.ctrl, ctrl, mparams, dt)

    # the push: the point-mass backend's profile and direction rule
    tick = state.tick.astype(jnp.result_type(dt))
    old = state.feet.foot_pos
    push_dir, force = push.tick_push(params.push, Vec2.of(state.push_dir),
                                     feet.pivot == support.LEFT, Vec2.of(old[0, :2]),
                                     Vec2.of(old[1, :2]), tick, dt)
    push_dir, force = push_dir.array(), force.array()
    return Plan(feet=feet, command=cmd, com_des=com_des, vel_des=vel_des, com_offset=com_offset,
                ctrl=ctrl, ctrl_seq=ctrl_seq, push_dir=push_dir, force=force)


def complete_tick(params: Params, state: MjxState, pl: Plan, data, meas: Measured, f_sum,
                  m_sum, finite, mparams: MjxParams = MjxParams()) -> tuple[MjxState, MjxTrace]:
    """The second half of a tick, everything after the physics: measured ZMP, outcome, freezing after a fall, trace.

    ``data`` / ``meas`` are the physics state and its :class:`Measured` at the end of the
    tick, ``f_sum`` / ``m_sum`` the contact sums of :func:`physics`, ``finite`` whether the
    physics state is finite. After a fall, and on a non-finite physics state, the whole state
    is frozen at its last value (the outcome of the falling tick is kept: it records the fall).
    """
    dt = params.dt
    feet, cmd = pl.feet, pl.command
    zmp_meas = measured_zmp(f_sum, m_sum, state.meas.com_pos[:2])
    grounded = support.grounded(feet.foot_pos[:, 2])
    out = outcome_lib.record_tick(
        state.outcome, cmd,
        t_next=(state.tick + 1) * dt,
        code=fall_check(meas, finite, mparams),
        swing_z=jnp.maximum(feet.foot_pos[0, 2], feet.foot_pos[1, 2]),  # the pivot's is 0
        width=jnp.where(grounded[0] & grounded[1],
                        jnp.abs(feet.foot_pos[0, 1] - feet.foot_pos[1, 1]), 0.0),
        impulse=Vec2.of(pl.force * dt),
        params=params,
    )
    force_est = (estimate_push(state.force_est, state.meas, meas, zmp_meas, params, mparams)
                 if mparams.push_estimate else state.force_est)
    new = MjxState(data=data, meas=meas, com_des=pl.com_des, vel_des=pl.vel_des, ctrl=pl.ctrl,
                   com_offset=pl.com_offset, feet=feet, zmp=zmp_meas, push_dir=pl.push_dir,
                   tick=state.tick + 1, outcome=out, force_est=force_est)
    keep = state.outcome.fell | ~finite
    frozen = jax.tree_util.tree_map(lambda old, nw: jnp.where(keep, old, nw), state, new)
    outcome = jax.tree_util.tree_map(lambda old, nw: jnp.where(state.outcome.fell, old, nw),
                                     state.outcome, out)
    new = frozen.replace(tick=state.tick + 1, outcome=outcome)
    base = Trace(t=state.tick * dt, com_pos=Vec2.of(state.meas.com_pos[:2]),
                 com_vel=Vec2.of(state.meas.com_vel[:2]), foot_pos=state.feet.foot_pos,
                 command=cmd, pivot=feet.pivot, force=Vec2.of(pl.force), fell=new.outcome.fell)
    trace = MjxTrace(
        base=base, zmp_meas=Vec2.of(zmp_meas), foot_force=f_sum / mparams.substeps,
        com_des=Vec2.of(pl.com_des), com_z=state.meas.com_pos[2], sole_pos=state.meas.sole_pos,
        sole_low=state.meas.sole_low, tilt=state.meas.tilt, ctrl=pl.ctrl_seq,
        qpos=state.data.qpos, qvel=state.data.qvel)
    return new, trace


def _finite(*arrays, xp=jnp):
    """Whether the physics state is finite: positions, velocities and the accelerations that
    the next step warm-starts from (a blow-up can leave qacc infinite with qpos still finite)."""
    ok = xp.all(xp.isfinite(arrays[0]))
    for a in arrays[1:]:
        ok = ok & xp.all(xp.isfinite(a))
    return ok


def step(params: Params, state: MjxState, method: MethodLike, record: bool = False,
         mparams: MjxParams = MjxParams()) -> tuple[MjxState, MjxTrace | None]:
    """One control tick: :func:`plan` -> :func:`physics` -> :func:`measure` ->
    :func:`complete_tick`. Same signature as :func:`lipmjax.backends.point_mass.step` (plus ``mparams``):
    returns (MjxState, MjxTrace or None); the trace only with ``record`` (static)."""
    pl = plan(params, state, method, mparams)
    data, f_sum, m_sum = physics(model_for(params, mparams), state.data, pl.ctrl_seq, pl.force,
                                 mparams.push_at_com)
    return _after_physics(params, state, pl, data, f_sum, m_sum, record, mparams)


def _after_physics(params, state, pl, data, f_sum, m_sum, record, mparams):
    """:func:`measure` -> :func:`complete_tick` (the trace only with ``record``)."""
    data, meas = measure(model_for(params, mparams), data)
    finite = _finite(data.qpos, data.qvel, data.qacc, data.qacc_warmstart)
    new, trace = complete_tick(params, state, pl, data, meas, f_sum, m_sum, finite, mparams)
    return new, (trace if record else None)


def _step_batch(params, state, method_of, extra, record, mparams):
    """:func:`step` of a batch (``method_of`` as in :func:`_scan_vmapped`), its physics by
    :func:`physics_batch`: the same computation as ``vmap(step)``, traced faster."""
    pl = jax.vmap(lambda p, e, s: plan(p, s, method_of(p, e), mparams))(params, extra, state)
    data, f_sum, m_sum = physics_batch(lambda p: model_for(p, mparams), params, state.data,
                                       pl.ctrl_seq, pl.force, mparams.push_at_com)
    return jax.vmap(lambda *a: _after_physics(*a, record, mparams))(
        params, state, pl, data, f_sum, m_sum)


def rollout(params: Params, method: MethodLike, n_steps: int, record: bool = False,
            mparams: MjxParams = MjxParams()):
    """Run ``n_steps`` control ticks from :func:`init` with one ``lax.scan``.

    Same signature and returns as :func:`lipmjax.backends.point_mass.rollout` (plus the optional
    ``mparams``): (final MjxState, Outcome with ``regained`` set, MjxTrace or None).
    ``method``, ``n_steps``, ``record`` and ``mparams.substeps`` are static.
    """

    def body(state, _):
        return step(params, state, method, record, mparams)

    state, trace = jax.lax.scan(body, init(params, mparams), None, length=n_steps)
    state, out = finish(params, state, mparams)
    return state, out, trace


def rollout_batch(params: Params, method: MethodLike, n_steps: int, record: bool = False,
                  mparams: MjxParams = MjxParams()):
    """:func:`rollout` of a batch: every leaf of ``params`` carries a leading batch axis
    (:func:`lipmjax.core.params.stack`), ``mparams`` is shared. Returns (Outcome, MjxTrace or None),
    batched (the final states are dropped: they hold a whole ``mjx.Data`` per scenario).

    One public function for small rigid-body batches (the tests, notebook 03): jitted by its
    callers, as everything here, with ``method``, ``n_steps`` and ``record`` static; callers with
    the same batch size, horizon and method compile the same program, so JAX's persistent
    compilation cache serves every process after the first (an MJX rollout takes about a minute
    to compile on a CPU)."""
    return _scan_vmapped(params, lambda p, _: method, None, n_steps, record, mparams)


def _scan_vmapped(params: Params, method_of, extra, n_steps: int, record: bool,
                  mparams: MjxParams):
    """:func:`rollout` of a batch (every leaf of ``params`` and ``extra`` batched) as one scan
    over vmapped ticks: ``method_of(p, e)`` gives row ``p``'s method (``e``: its row of
    ``extra``). The same computation as ``vmap(rollout)``, traced faster: vmapping a scan
    re-batches its body until the carry's batching is settled (about half of the tracing time
    of an MJX rollout); here the tick is traced under ``vmap`` once (:func:`_step_batch`).
    Returns (Outcome, MjxTrace or None) with the row axis first."""
    state = jax.vmap(lambda p: init(p, mparams))(params)

    def body(state, _):
        return _step_batch(params, state, method_of, extra, record, mparams)

    state, trace = jax.lax.scan(body, state, None, length=n_steps)
    _, out = jax.vmap(lambda p, s: finish(p, s, mparams))(params, state)
    return out, jax.tree_util.tree_map(lambda x: jnp.swapaxes(x, 0, 1), trace)


def rollout_methods(params: Params, methods: tuple, n_steps: int, record: bool = False,
                    mparams: MjxParams = MjxParams()):
    """:func:`rollout_batch` of each of ``methods`` (names, static) on the same batch, in one
    program: the physics is traced and compiled once for all of them
    (:func:`lipmjax.core.stepping.switch`), not once per method. Returns (Outcome, MjxTrace or None)
    with leading axes (method, row): row ``[k, i]`` is ``methods[k]``'s rollout of row ``i``
    (each row checked against MuJoCo C in tests/mjx_common.py). The tests and notebook 03 call
    it with the same batch and horizon, so that JAX's persistent compilation cache serves all
    of them."""
    return stepping.over_methods(
        lambda rows, index: _scan_vmapped(rows, lambda p, i: stepping.switch(methods, i), index,
                                          n_steps, record, mparams), params, methods)


def finish(params: Params, state: MjxState,
           mparams: MjxParams = MjxParams()) -> tuple[MjxState, Outcome]:
    """The end of a rollout (:func:`lipmjax.backends.point_mass.finish` plus ``mparams``): the outcome's
    ``regained``, evaluated on the COM state the controller observes (the state its oscillator
    is on; the measured COM's lateral amplitude is 5-10 % below the reference's, docs/mjx.md).
    Returns (MjxState with that outcome, Outcome)."""
    zeta0 = dynamics.zeta(params.robot.g, params.robot.z0)
    _, _, com, vel = controller_input(params, state, mparams)
    ref = oscillator.reference(Vec2.of(params.oscillator.com_ref), params.reference.recenter,
                               Vec2.of(com), 0.5 * (state.feet.foot_pos[0, 1]
                                                    + state.feet.foot_pos[1, 1]))
    out = outcome_lib.set_regained(state.outcome, Vec2.of(com), Vec2.of(vel), ref.y,
                                   state.tick * params.dt, params, zeta0)
    return state.replace(outcome=out), out


# ---------------------------------------------------------------------------------------
# The same controller closed-loop on MuJoCo C physics (host loop; the tests' reference)


@functools.cache
def _jitted(methods: tuple):
    """init, :func:`start_state` of a given physics state, plan, complete_tick and finish,
    jitted; ``plan`` takes the index of its method in ``methods`` as a traced argument
    (:func:`lipmjax.core.stepping.switch`), so that one compiled plan serves every method (each
    compiles in seconds on a CPU; the index runs one branch)."""

    def plan_of(params, state, index, mparams):
        return plan(params, state, stepping.switch(methods, index), mparams)

    return (jax.jit(init), jax.jit(_start_from), jax.jit(plan_of), jax.jit(complete_tick),
            jax.jit(finish))


def _start_from(params: Params, qpos, qvel, meas: Measured, mparams: MjxParams) -> MjxState:
    """:func:`start_state` of the physics state (qpos, qvel) measured as ``meas``."""
    data = mjx.make_data(model_for(params, mparams))
    return start_state(params, data.replace(qpos=qpos, qvel=qvel, ctrl=qpos[7:]), meas)


def rollout_c(params: Params, method: MethodLike, n_steps: int, mparams: MjxParams = MjxParams(),
              start=None):
    """:func:`rollout` (``record=True``) with MuJoCo C (``mj_step``, float64) as the physics.

    The identical :func:`init`, :func:`plan` and :func:`complete_tick` (jitted, in the default JAX
    dtype) run on the host every tick; only :func:`physics` / :func:`measure` are replaced by
    :func:`physics_c` / :func:`measure_c`. ``params`` / ``mparams`` unbatched. ``start``: an
    optional physics state ``(qpos, qvel)`` to start from instead of :func:`init`'s, e.g. the
    first tick of an MJX rollout's trace (``MjxTrace.qpos[0]``, ``qvel[0]``: then both loops
    start from the same state, and :func:`init` need not be compiled again); the rest of the
    starting state is :func:`start_state`'s, measured by :func:`measure_c`. Slow (a Python
    loop over ticks): a reference for tests, not for sweeps. Returns (final MjxState, Outcome,
    MjxTrace stacked on the host).
    """
    method = methods_lib.get(method)
    names = methods_lib.names()  # the registered methods share one plan; an unregistered one alone
    registered = method.name in names and methods_lib.get(method.name) is method
    group, index = (names, names.index(method.name)) if registered else ((method,), 0)
    j_init, j_start, j_plan, j_complete, j_finish = _jitted(group)
    mc = c_model_for(params, mparams)
    dc = mujoco.MjData(mc)
    if start is None:
        state = j_init(params, mparams)
        qpos, qvel = state.data.qpos, state.data.qvel
    else:
        qpos, qvel = start
    dc.qpos[:] = np.asarray(qpos, np.float64)
    dc.qvel[:] = np.asarray(qvel, np.float64)
    dc.ctrl[:] = dc.qpos[7:]  # the servo references of a start: the joint angles
    if start is not None:
        dtype = np.dtype(jnp.result_type(float))  # the default JAX dtype, as the stages run
        meas = jax.tree_util.tree_map(lambda x: np.asarray(x, dtype), measure_c(mc, dc))
        state = j_start(params, np.asarray(qpos, dtype), np.asarray(qvel, dtype), meas, mparams)
    dtype = np.dtype(state.meas.com_pos.dtype)  # host arrays in it: jit moves them (no eager op)
    traces = []
    for _ in range(n_steps):
        pl = j_plan(params, state, np.int32(index), mparams)
        if bool(state.outcome.fell):  # frozen in MJX; keep the C physics frozen as well
            f_sum, m_sum = np.zeros(2), np.zeros((2, 2))
        else:
            f_sum, m_sum = physics_c(mc, dc, pl.ctrl_seq, np.asarray(pl.force, np.float64),
                                     mparams.push_at_com)
        meas = jax.tree_util.tree_map(lambda x: np.asarray(x, dtype), measure_c(mc, dc))
        finite = bool(_finite(dc.qpos, dc.qvel, dc.qacc, dc.qacc_warmstart, xp=np))
        data = state.data.replace(qpos=np.asarray(dc.qpos, dtype), qvel=np.asarray(dc.qvel, dtype))
        state, trace = j_complete(params, state, pl, data, meas, np.asarray(f_sum, dtype),
                                  np.asarray(m_sum, dtype), np.asarray(finite), mparams)
        traces.append(trace)
    trace = jax.tree_util.tree_map(lambda *x: np.stack([np.asarray(v) for v in x]), *traces)
    state, out = j_finish(params, state, mparams)
    return state, out, trace


def sweep_params(sweep) -> MjxParams | None:
    """The rigid body's own parameters for a sweep section (the registry's hook,
    :meth:`lipmjax.backends.Backend.sweep_params`): the robot's limits on with ``sweep.limits``
    (:meth:`MjxParams.with_limits`), the push estimator with ``sweep.push_estimate``
    (``MjxParams.push_estimate``); None (the defaults, :class:`MjxParams`) with neither."""
    if not any(sweep.backend_switches):
        return None
    own = MjxParams().with_limits() if sweep.limits else MjxParams()
    return own.replace(push_estimate=sweep.push_estimate)
