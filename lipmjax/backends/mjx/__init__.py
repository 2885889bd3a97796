"""The rigid-body backend: ``init`` / ``step`` / ``rollout`` / ``finish`` of the biped in MuJoCo
MJX, with the point-mass backend's signatures (:mod:`lipmjax.backends.point_mass`; the rigid body's own
:class:`MjxParams` an optional last argument) and the same :class:`~lipmjax.core.outcome.Outcome`.
Registered as ``"mjx"`` in :mod:`lipmjax.backends`.

The same controller as the point-mass backend (:func:`lipmjax.core.controller.control`, unchanged,
at the control period ``params.dt``) drives a rigid-body model of mighty
(``lipmjax/assets/mighty.xml``: a free torso and two 5-hinge legs on position servos). One
control tick, in order (docs/mjx.md), one module per stage:

  observe   (:mod:`~lipmjax.backends.mjx.observer`) the measured COM (``subtree_com`` of the torso,
            velocity from ``cvel``) and the COM-ZMP reference model pulled toward it
            (:func:`observe_com`)
  control   desired ZMP, saturation, pivot, potential / phase, foot references (the shared
            controller, on the observed COM)
  desired COM  the reference model integrated over the tick with the saturated desired ZMP
            (:func:`desired_com`, the paper's "conversion with a disturbance observer")
  IK        (:mod:`~lipmjax.backends.mjx.ik`) pelvis target (:func:`torso_target`) and analytic leg IK
            (:func:`leg_ik`) to the controller's foot references -> servo references
  push      ``xfrc_applied`` on the torso, the profile of :mod:`lipmjax.core.push`
  physics   (:mod:`~lipmjax.backends.mjx.physics`) ``substeps`` MJX steps, servo references
            interpolated over the tick; the measured ZMP (centre of pressure of the sole
            contact forces) accumulated (:func:`physics`)
  outcome   (:mod:`~lipmjax.backends.mjx.outcome`) measure -> MJX fall criteria -> the shared
            :func:`lipmjax.core.outcome.record_tick`.

:mod:`~lipmjax.backends.mjx.model` holds :class:`MjxParams` and the model; :mod:`~lipmjax.backends.mjx.rollout`
the stages in order: :func:`plan` is everything before the physics and :func:`complete_tick`
everything after, so that :func:`rollout_c` can run the identical controller closed-loop on
MuJoCo C physics (the reference the tests compare MJX against); :func:`finish` ends a rollout.

Statics: ``method``, ``n_steps``, ``record`` and ``MjxParams.substeps``. Everything numeric
(Params, servo gains, friction, contact stiffness, observer time constants, fall thresholds) is
traced, so ``jax.vmap`` over a batched :class:`~lipmjax.core.params.Params` and/or
:class:`MjxParams` works. Pure and un-jitted: callers jit (CONTRIBUTING.md, "Code conventions").
"""

# first: imports mujoco.mjx without its import-time prints on stdout (lipmjax/backends/mjx/_quiet.py)
from lipmjax.backends.mjx import _quiet  # noqa: F401, I001
from lipmjax.backends.mjx.ik import (
    joint_targets,
    leg_ik,
    pose_com,
    pose_qpos,
    servo_inputs,
    torso_target,
)
from lipmjax.backends.mjx.model import (
    MODEL_FILE,
    Geometry,
    MjxParams,
    c_model_for,
    geometry,
    load_model,
    model_for,
)
from lipmjax.backends.mjx.observer import (
    Measured,
    controller_input,
    desired_com,
    measure,
    measure_c,
    observe_com,
)
from lipmjax.backends.mjx.outcome import fall_check, support_margin
from lipmjax.backends.mjx.physics import (
    MIN_NORMAL_FORCE,
    measured_zmp,
    physics,
    physics_c,
    sole_contact,
)
from lipmjax.backends.mjx.rollout import (
    MjxState,
    MjxTrace,
    Plan,
    complete_tick,
    finish,
    init,
    plan,
    rollout,
    rollout_batch,
    rollout_c,
    rollout_methods,
    start_state,
    step,
    sweep_params,
)

__all__ = [
    "MIN_NORMAL_FORCE", "MODEL_FILE", "Geometry", "Measured", "MjxParams", "MjxState", "sweep_params",
    "MjxTrace", "Plan", "c_model_for", "complete_tick", "controller_input", "desired_com",
    "fall_check", "finish", "geometry", "init", "joint_targets", "leg_ik", "load_model",
    "measure", "measure_c", "measured_zmp", "model_for", "observe_com", "physics", "physics_c",
    "plan", "pose_com", "pose_qpos", "rollout", "rollout_batch", "rollout_c", "rollout_methods",
    "servo_inputs", "sole_contact", "start_state", "step", "support_margin", "torso_target",
]
