"""Parameters of the point-mass biped and both stepping controllers.

Every numeric field is a traced leaf (STYLE.md rule 2): a sweep may batch any of them with
``vmap`` and changing a value never recompiles. Defaults are the robot "mighty" as read in
``docs/model.md`` (public numbers from ``shared/paper/NOTES.md``) and the gains tuned in
``docs/tuning.md``.

Parameters are validated on the host by :func:`validate` before any work starts; invalid
values raise :class:`ParameterError` naming the dotted field, the value and what is allowed.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Iterator

import numpy as np

from lipmjax.struct import pytree_dataclass


def _vec(*values: float):
    return dataclasses.field(default_factory=lambda: np.asarray(values, dtype=np.float64))


@pytree_dataclass
class Robot:
    """The point-mass robot (mighty's numbers, NOTES.md).

    Attributes:
      mass: () [kg] total mass, on which push forces act (F / m in the LIPM, eq. 1 + push).
      z0: () [m] COM height above the ZMP plane (eq. 3).
      g: () [m/s^2] gravity (eq. 3).
      sole_half: (2,) [m] half extents of the rectangular sole, (fore-aft, lateral).
      foot_y: () [m] nominal lateral position of the left sole centre (right is -foot_y).
      com_reach: () [m] largest horizontal distance from the COM to a grounded sole centre
        that the legs allow: sqrt(leg^2 - z0^2) with mighty's hip-to-sole 0.31 m
        (the ``com_reach`` fall criterion, docs/falls.md).
    """

    mass: Any = 5.531
    z0: Any = 0.26
    g: Any = 9.8
    sole_half: Any = _vec(0.0495, 0.036)
    foot_y: Any = 0.042
    com_reach: Any = 0.169


@pytree_dataclass
class Oscillator:
    """COM-ZMP oscillator of eqs. (5)-(8), one set of gains per horizontal axis (x, y).

    Attributes:
      q: (2,) [-] pole ratio q of eq. (6) for (x, y); lateral poles (1, 1.5) give q_y = 1.5.
      rho: (2,) [-] rho of eq. (7); 0 is the stability-maximised regulator (sagittal default),
        1 the harmonic limit cycle (lateral default, stepping in place).
      k: () [-] k of eq. (7).
      r: () [m] nominal half distance between the feet (eq. 7), the ZMP swing amplitude.
      com_ref: (2,) [m] world, the referential COM position (d_x, d_y) of eq. (6).
    """

    q: Any = _vec(1.5, 1.5)
    rho: Any = _vec(0.0, 1.0)
    k: Any = 1.0
    r: Any = 0.042
    com_ref: Any = _vec(0.0, 0.0)


@pytree_dataclass
class Reach:
    """Reachable range F_R of the swing foot (eq. 18), relative to the pivot foot.

    Attributes:
      width_min: () [m] smallest lateral centre distance from the pivot foot (the nominal
        stance width 2 * foot_y: F_R's inner edge is the nominal foot position; it also keeps
        the soles apart, preventing self-collision).
      width_max: () [m] largest lateral centre distance (pedi2: out to 0.2 m from the
        reference, i.e. 0.242 m from a nominal pivot).
      length: () [m] fore-aft half range about the pivot foot (pedi2: +-0.2 m).
    """

    width_min: Any = 0.084
    width_max: Any = 0.242
    length: Any = 0.2


@pytree_dataclass
class Previous:
    """Previous method: ZMP-phase lift (eqs. 11-17) and PD foot tracking (eq. 21).

    Attributes:
      h: () [m] nominal lifting height (the paper: 0.025 m).
      kp: () [1/s^2] stiffness K_p of eq. (21), every axis (pedi2: 3000).
      kd: () [1/s] damping K_d of eq. (21), every axis (pedi2: 50).
    """

    h: Any = 0.025
    kp: Any = 3000.0
    kd: Any = 50.0


@pytree_dataclass
class Proposed:
    """Proposed method: LIPM-potential reference foot velocity (eqs. 31-35), tracking (36).

    Values tuned for a clean in-place cycle on mighty (docs/tuning.md); the paper gives none.

    Attributes:
      h: () [m] upper bound of the lifting height (the paper: 0.025 m).
      v_max: () [m/s] maximum vertical velocity of eq. (31).
      a: () [1/m] height gain of eq. (31): slows the rise within about 1/a * Phi of h.
      b: () [-] potential gain b of eqs. (32)-(33).
      c: () [-] lowest fraction c of the horizontal gain, eqs. (32)-(33); in [0, 1].
      k_p: () [1/s] horizontal gain k_px = k_py of eqs. (32)-(33).
      beyond_gain: () [-] factor on the horizontal gain once the foot has passed its
        destination on an axis (property 6); >= 1.
      v_xy_max: () [m/s] bound on the horizontal reference speed (property 7).
      k_d: () [1/s] velocity tracking gain K_D of eq. (36), every axis.
    """

    h: Any = 0.025
    v_max: Any = 100.0
    a: Any = 0.2
    b: Any = 100.0
    c: Any = 0.3
    k_p: Any = 120.0
    beyond_gain: Any = 2.0
    v_xy_max: Any = 1.5
    k_d: Any = 100.0


@pytree_dataclass
class Push:
    """An external horizontal force on the COM.

    Attributes:
      magnitude: () [N] force magnitude, >= 0.
      duration: () [s] how long the force acts, >= 0.
      onset: () [s] when the force starts, >= 0.
      direction: () [deg] from +x toward +y in the horizontal plane (ignored if toward_swing).
      toward_swing: () [bool] if true the force is lateral, from the pivot (supporting) foot
        toward the swing foot as they are at the onset (the paper's experiment).

    Between control ticks the force is spread exactly: tick k carries the average force
    over [t_k, t_k + dt], so the delivered impulse is exactly magnitude * duration
    (docs/model.md, "Push").
    """

    magnitude: Any = 0.0
    duration: Any = 0.0
    onset: Any = 0.0
    direction: Any = 90.0
    toward_swing: Any = False


@pytree_dataclass
class Initial:
    """Initial COM state (feet start grounded at their nominal positions).

    Attributes:
      com_pos: (2,) [m] world, initial COM position (a small lateral offset starts the cycle).
      com_vel: (2,) [m/s] world, initial COM velocity.
    """

    com_pos: Any = _vec(0.0, 0.005)
    com_vel: Any = _vec(0.0, 0.0)


@pytree_dataclass
class FallCriteria:
    """Thresholds of the outcome stage (docs/falls.md).

    Attributes:
      regained_tol: () [-] cycle counted as regained at the end when |gamma (q+1)/r - 1| is
        below this and the last touchdown is less than one cycle period old.
    """

    regained_tol: Any = 0.1


@pytree_dataclass
class Params:
    """Everything one rollout needs; any numeric leaf may carry a batch axis.

    Attributes:
      robot, oscillator, reach, previous, proposed, push, initial, falls: see their classes.
      dt: () [s] control period (the paper: 0.01 s); the ZMP is held over it.
    """

    robot: Robot = dataclasses.field(default_factory=Robot)
    oscillator: Oscillator = dataclasses.field(default_factory=Oscillator)
    reach: Reach = dataclasses.field(default_factory=Reach)
    previous: Previous = dataclasses.field(default_factory=Previous)
    proposed: Proposed = dataclasses.field(default_factory=Proposed)
    push: Push = dataclasses.field(default_factory=Push)
    initial: Initial = dataclasses.field(default_factory=Initial)
    falls: FallCriteria = dataclasses.field(default_factory=FallCriteria)
    dt: Any = 0.01


class ParameterError(ValueError):
    """A parameter value is out of its allowed range, non-finite or unknown."""


# Allowed ranges, by dotted name: (low, low_inclusive, high, high_inclusive). Every numeric
# leaf must also be finite. Anything not listed is only required to be finite.
_INF = math.inf
RANGES: dict[str, tuple[float, bool, float, bool]] = {
    "robot.mass": (0.0, False, _INF, False),
    "robot.z0": (0.0, False, _INF, False),
    "robot.g": (0.0, False, _INF, False),
    "robot.sole_half": (0.0, False, _INF, False),
    "robot.foot_y": (0.0, False, _INF, False),
    "robot.com_reach": (0.0, False, _INF, False),
    "oscillator.q": (0.0, False, _INF, False),
    "oscillator.rho": (0.0, True, _INF, False),
    "oscillator.k": (0.0, False, _INF, False),
    "oscillator.r": (0.0, False, _INF, False),
    "reach.width_min": (0.0, True, _INF, False),
    "reach.width_max": (0.0, False, _INF, False),
    "reach.length": (0.0, True, _INF, False),
    "previous.h": (0.0, False, _INF, False),
    "previous.kp": (0.0, False, _INF, False),
    "previous.kd": (0.0, True, _INF, False),
    "proposed.h": (0.0, False, _INF, False),
    "proposed.v_max": (0.0, False, _INF, False),
    "proposed.a": (0.0, False, _INF, False),
    "proposed.b": (0.0, True, _INF, False),
    "proposed.c": (0.0, True, 1.0, True),
    "proposed.k_p": (0.0, False, _INF, False),
    "proposed.beyond_gain": (1.0, True, _INF, False),
    "proposed.v_xy_max": (0.0, False, _INF, False),
    "proposed.k_d": (0.0, False, _INF, False),
    "push.magnitude": (0.0, True, _INF, False),
    "push.duration": (0.0, True, _INF, False),
    "push.onset": (0.0, True, _INF, False),
    "falls.regained_tol": (0.0, False, _INF, False),
    "dt": (0.0, False, _INF, False),
}


def iter_leaves(params: Params) -> Iterator[tuple[str, Any]]:
    """Yield (dotted name, value) for every leaf of ``params``, in pytree order."""

    def walk(obj: Any, prefix: str) -> Iterator[tuple[str, Any]]:
        if dataclasses.is_dataclass(obj):
            for f in dataclasses.fields(obj):
                yield from walk(getattr(obj, f.name), f"{prefix}{f.name}.")
        else:
            yield prefix[:-1], obj

    yield from walk(params, "")


def leaf_names() -> list[str]:
    """Every dotted parameter name, e.g. ``proposed.k_p``."""
    return [name for name, _ in iter_leaves(Params())]


def _describe(lo: float, lo_inc: bool, hi: float, hi_inc: bool) -> str:
    if hi == _INF:
        return f"{'>=' if lo_inc else '>'} {lo:g}"
    return f"in {'[' if lo_inc else '('}{lo:g}, {hi:g}{']' if hi_inc else ')'}"


def validate(params: Params) -> Params:
    """Check every leaf on the host; raise :class:`ParameterError` on the first bad one.

    Accepts batched leaves (any shape): every element must satisfy the range. Returns
    ``params`` unchanged so it can be chained.
    """
    for name, value in iter_leaves(params):
        if name == "push.toward_swing":
            arr = np.asarray(value)
            if arr.dtype != np.bool_ and not np.all(np.isin(arr, (0, 1))):
                raise ParameterError(f"parameter '{name}' = {value!r}: must be true or false")
            continue
        try:
            arr = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError) as err:
            raise ParameterError(f"parameter '{name}' = {value!r}: must be a number") from err
        bad = ~np.isfinite(arr)
        if bad.any():
            raise ParameterError(
                f"parameter '{name}' = {arr[bad].flat[0]!r}: must be finite (no NaN or inf)"
            )
        if name in RANGES:
            lo, lo_inc, hi, hi_inc = RANGES[name]
            ok = (arr >= lo if lo_inc else arr > lo) & (arr <= hi if hi_inc else arr < hi)
            if not ok.all():
                raise ParameterError(
                    f"parameter '{name}' = {arr[~ok].flat[0]:g}: must be "
                    f"{_describe(lo, lo_inc, hi, hi_inc)}"
                )
    _check_relations(params)
    return params


def _check_relations(params: Params) -> None:
    reach, robot = params.reach, params.robot
    w_min, w_max = np.asarray(reach.width_min), np.asarray(reach.width_max)
    if np.any(w_max < w_min):
        raise ParameterError(
            f"parameter 'reach.width_max' = {np.min(w_max):g}: must be >= reach.width_min "
            f"= {np.max(w_min):g}"
        )
    if np.any(2.0 * np.asarray(robot.sole_half)[..., 1] > w_min):
        raise ParameterError(
            f"parameter 'reach.width_min' = {np.min(w_min):g}: must be >= the sole width "
            f"2 * robot.sole_half[1] = {2 * np.max(np.asarray(robot.sole_half)[..., 1]):g}, "
            "or the soles could overlap"
        )


def set_by_name(params: Params, name: str, value: Any) -> Params:
    """Return ``params`` with the leaf at dotted ``name`` replaced by ``value``."""
    names = leaf_names()
    if name not in names:
        import difflib

        close = difflib.get_close_matches(name, names, n=1)
        hint = f" (did you mean '{close[0]}'?)" if close else ""
        raise ParameterError(f"unknown parameter '{name}'{hint}; known: {', '.join(names)}")
    if isinstance(value, (list, tuple)):
        value = np.asarray(value, dtype=np.float64)  # one (n,) leaf, not a pytree of n leaves
    return _replace_path(params, name.split("."), value)


def _replace_path(obj: Any, path: list[str], value: Any) -> Any:
    head, rest = path[0], path[1:]
    new = _replace_path(getattr(obj, head), rest, value) if rest else value
    return obj.replace(**{head: new})


def as_arrays(params: Params, dtype: Any = None) -> Params:
    """Every leaf as a JAX array: floats in ``dtype`` (default: JAX's default float),
    ``push.toward_swing`` as bool."""
    import jax
    import jax.numpy as jnp

    dtype = dtype or jnp.zeros(()).dtype
    paths, treedef = jax.tree_util.tree_flatten_with_path(params)
    leaves = []
    for path, leaf in paths:
        is_flag = jax.tree_util.keystr(path).endswith(".toward_swing")
        leaves.append(jnp.asarray(leaf, bool if is_flag else dtype))
    return jax.tree_util.tree_unflatten(treedef, leaves)
