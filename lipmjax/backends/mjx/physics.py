"""Physics of one tick (:func:`physics` in MJX, :func:`physics_c` in MuJoCo C) and the
measured ZMP, the centre of pressure of the sole contact forces (:func:`sole_contact`,
:func:`measured_zmp`) (docs/mjx.md, "One control tick", steps 7-9)."""

from __future__ import annotations

import contextlib

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx
from mujoco.mjx._src import derivative as _mjx_derivative  # see _clamp_aware_derivative
from mujoco.mjx._src.types import BiasType, DisableBit, DynType, GainType

from lipmjax.backends.mjx.model import geometry

# [N] Contacts carrying less normal force than this in total over a tick leave the measured ZMP
# undefined; it is then reported at the COM's ground projection. Far below the robot's weight
# (54 N), far above the solver's residual on separated contacts (exactly 0).
MIN_NORMAL_FORCE = 1e-3


def _solver_contacts(d: mjx.Data):
    """The contacts of the last step and the constraint forces of the solver:
    (``d._impl.contact``, ``d._impl.efc_force``). The one place that reads MJX internals.

    Why internals: MJX's public ``mjx.Data`` has no contact or ``efc_force`` fields (they live
    in the implementation-specific ``d._impl``), and no public MJX function gives the solver's
    force per contact. ``mujoco.mjx._src.support.contact_force`` (mujoco-mjx 4.1.0) does, but it
    is private (``_src``, not exported by ``mujoco.mjx``), reads the same ``d._impl`` fields,
    and decodes one contact per call. The contact layout used here (``efc_address``, ``geom``,
    ``pos``) is the JAX implementation's (``mjx.put_model(..., impl="jax")``,
    :func:`~lipmjax.backends.mjx.model.model_for`); if a mujoco-mjx upgrade moves these fields, this
    helper is what to change (tests/test_mjx.py checks the measured ZMP against the real soles
    and against MuJoCo C's ``mj_contactForce``).
    """
    impl = d._impl
    return impl.contact, impl.efc_force


def sole_contact(m: mjx.Model, d: mjx.Data):
    """Normal force per sole and the sum of force times contact point, from the solver.

    Pyramidal cone, condim 3: a contact's normal force is the sum of its 4 pyramid-edge forces
    ``efc_force[adr:adr + 4]`` (MuJoCo's ``mju_decodePyramid``, MJX's
    ``support.contact_force``). Separated contacts carry zero force. The floor is the plane
    z = 0 and every contact point lies on it (to within the penetration), so the centre of
    pressure sum(f_n p) / sum(f_n) is the ZMP. Returns (f_n (2,) [N], sum f_n p_xy (2, 2)).
    """
    con, efc_force = _solver_contacts(d)
    rows = np.asarray(con.efc_address)[:, None] + np.arange(4)[None]
    f_n = efc_force[rows].sum(-1)
    left = jnp.isin(con.geom, jnp.asarray(geometry().sole_geoms[0])).any(-1)
    f = jnp.where(jnp.stack([left, ~left]), f_n[None], 0.0)  # (2, ncon)
    return f.sum(-1), f @ con.pos[:, :2]


def physics(m: mjx.Model, d: mjx.Data, ctrl_seq, force, at_com: bool = False):
    """One control tick of MJX physics: one ``mjx.step`` per row of ``ctrl_seq``.

    The push ``force`` (2,) [N] acts on the torso's COM (``xfrc_applied``) over the whole tick;
    ``at_com`` (static, ``MjxParams.push_at_com``): at the whole-body COM instead (the torso
    also gets the torque of that force about its own COM), as the point mass is pushed.
    Returns (data, f_n (2,) summed over the substeps, sum f_n p_xy (2, 2) summed likewise).
    """
    zeros = (jnp.zeros(2, force.dtype), jnp.zeros((2, 2), force.dtype))
    return _substeps(lambda d, ctrl: _substep(m, d, ctrl), _pushed(d, force, at_com), ctrl_seq,
                     zeros)


def physics_batch(model_of, params, d: mjx.Data, ctrl_seq, force, at_com: bool = False):
    """:func:`physics` of a batch: a leading row axis on ``params``, ``d``, ``ctrl_seq`` and
    ``force``; row i's model is ``model_of(params_i)``. The substeps are one scan over a
    vmapped ``mjx.step``: the same computation as ``vmap(physics)``, traced faster (vmapping a
    scan re-batches its body until the batching of its carry is settled)."""
    n = force.shape[0]
    zeros = (jnp.zeros((n, 2), force.dtype), jnp.zeros((n, 2, 2), force.dtype))
    step = jax.vmap(lambda p, d, ctrl: _substep(model_of(p), d, ctrl))
    return _substeps(lambda d, ctrl: step(params, d, ctrl),
                     jax.vmap(lambda d, f: _pushed(d, f, at_com))(d, force),
                     jnp.swapaxes(ctrl_seq, 0, 1), zeros)


def _lever_torque(com, torso_com, force, xp=jnp):
    """[N m] the torque about the torso's COM of a horizontal ``force`` (2,) applied at the
    whole-body COM ``com`` (3,): (com - torso_com) x (F_x, F_y, 0)."""
    return xp.cross(com - torso_com, xp.concatenate([force, xp.zeros(1, force.dtype)]))


def _pushed(d: mjx.Data, force, at_com: bool = False) -> mjx.Data:
    torso = geometry().torso
    d = d.replace(xfrc_applied=d.xfrc_applied.at[torso, :2].set(force))
    if at_com:  # (the kinematics of d are those of the tick's start: measure)
        torque = _lever_torque(d.subtree_com[torso], d.xipos[torso], force)
        d = d.replace(xfrc_applied=d.xfrc_applied.at[torso, 3:].set(torque))
    return d


_MJX_DERIV_SMOOTH_VEL = _mjx_derivative.deriv_smooth_vel


def deriv_smooth_vel_clamped(m: mjx.Model, d: mjx.Data):
    """d qfrc_smooth / d qvel as MuJoCo C computes it for the implicit integrators: MJX's
    (mujoco-mjx 4.2.0, ``derivative.deriv_smooth_vel``) without the velocity term of every
    actuator whose force is clamped at its ``forcerange``.

    A clamped actuator's force is pinned at the bound and no longer depends on the velocity,
    so MuJoCo C's ``mjd_actuator_vel`` skips it (``force <= range[0] || force >= range[1]``;
    MuJoCo Warp does the same). MJX adds every actuator's ``kv`` to ``qDeriv``: a servo held
    at its effort limit is still integrated as a damper, which damps the joints of a robot
    whose servos saturate and made MJX recover pushes that MuJoCo C does not
    (docs/mjx.md, "MJX against MuJoCo C with the limits on"). Without effort limits
    (``forcerange`` +-inf) nothing is clamped and the result is MJX's, bit for bit (the
    subtracted term is exactly zero)."""
    qderiv = _MJX_DERIV_SMOOTH_VEL(m, d)
    if (qderiv is None or m.opt.disableflags & DisableBit.ACTUATION
            or not np.any(np.asarray(m.actuator_forcelimited))):
        return qderiv
    f = d.actuator_force
    lo, hi = m.actuator_forcerange[:, 0], m.actuator_forcerange[:, 1]
    clamped = jnp.asarray(m.actuator_forcelimited) & ((f <= lo) | (f >= hi))
    bias_vel = m.actuator_biasprm[:, 2] * (m.actuator_biastype == BiasType.AFFINE)
    gain_vel = m.actuator_gainprm[:, 2] * (m.actuator_gaintype == GainType.AFFINE)
    ctrl = d.ctrl.at[m.actuator_dyntype != DynType.NONE].set(d.act)
    vel = jnp.where(clamped, bias_vel + gain_vel * ctrl, 0.0)
    moment = d._impl.actuator_moment
    return qderiv - moment.T @ (moment * vel[:, None])


@contextlib.contextmanager
def _clamp_aware_derivative():
    """While ``mjx.step`` is traced, MJX's implicit integrator reads the velocity derivative
    from :func:`deriv_smooth_vel_clamped` (MJX looks ``derivative.deriv_smooth_vel`` up when
    it traces ``implicit``; the original is back after the trace, so other MJX code in the
    process is untouched). A private module of MJX, like :func:`_solver_contacts`: a
    mujoco-mjx upgrade that moves it fails here loudly (tests/test_mjx.py checks a saturated
    servo against MuJoCo C)."""
    _mjx_derivative.deriv_smooth_vel = deriv_smooth_vel_clamped
    try:
        yield
    finally:
        _mjx_derivative.deriv_smooth_vel = _MJX_DERIV_SMOOTH_VEL


def step(m: mjx.Model, d: mjx.Data) -> mjx.Data:
    """``mjx.step`` with MuJoCo C's implicit treatment of clamped actuators
    (:func:`deriv_smooth_vel_clamped`)."""
    with _clamp_aware_derivative():
        return mjx.step(m, d)


def _substep(m: mjx.Model, d: mjx.Data, ctrl):
    """One :func:`step` with servo inputs ``ctrl``: (data, f_n (2,), sum f_n p_xy (2, 2))."""
    d = step(m, d.replace(ctrl=ctrl))
    return (d, *sole_contact(m, d))


def _substeps(substep, d, ctrl_seq, zeros):
    """``substep(d, ctrl)`` over the rows of ``ctrl_seq`` (one scan), its contact sums added."""

    def body(carry, ctrl):
        d, f_sum, m_sum = carry
        d, f_n, moment = substep(d, ctrl)
        return (d, f_sum + f_n, m_sum + moment), None

    (d, f_sum, m_sum), _ = jax.lax.scan(body, (d, *zeros), ctrl_seq)
    return d, f_sum, m_sum


def physics_c(m: mujoco.MjModel, d: mujoco.MjData, ctrl_seq, force, at_com: bool = False):
    """:func:`physics` in MuJoCo C (``mj_step``; ``mj_contactForce``). Modifies ``d``."""
    geo = geometry()
    left = set(int(g) for g in geo.sole_geoms[0])
    d.xfrc_applied[:] = 0.0
    d.xfrc_applied[geo.torso, :2] = force
    if at_com:
        d.xfrc_applied[geo.torso, 3:] = _lever_torque(
            d.subtree_com[geo.torso], d.xipos[geo.torso], np.asarray(force, np.float64), np)
    f_sum, m_sum, wrench = np.zeros(2), np.zeros((2, 2)), np.zeros(6)
    for ctrl in np.asarray(ctrl_seq, np.float64):
        d.ctrl[:] = ctrl
        mujoco.mj_step(m, d)
        for i in range(d.ncon):
            mujoco.mj_contactForce(m, d, i, wrench)
            geom1, geom2 = (int(g) for g in d.contact.geom[i])
            foot = 0 if (geom1 in left or geom2 in left) else 1
            f_sum[foot] += wrench[0]
            m_sum[foot] += wrench[0] * d.contact.pos[i, :2]
    return f_sum, m_sum


def measured_zmp(f_sum, m_sum, fallback):
    """Centre of pressure of both soles over the tick; ``fallback`` if nothing touches."""
    total = f_sum[0] + f_sum[1]
    ok = total > MIN_NORMAL_FORCE
    return jnp.where(ok, (m_sum[0] + m_sum[1]) / jnp.where(ok, total, 1.0), fallback)
