"""Parameters of the point-mass biped and of the registered stepping methods.

Every numeric field is a traced leaf (docs/paper.md, CONTRIBUTING.md "static vs traced"): a
sweep may batch any of them with ``vmap`` and changing a value never recompiles. Defaults are
the robot "mighty" as read in ``docs/paper.md`` (public numbers and their sources) and the gains
tuned in ``docs/tuning.md``. The sections shared by every method are defined here; each
stepping method brings its own gain section (``SteppingMethod.gains``, defined in the method's
module), and ``Params()`` holds one per registered method (:class:`Gains`): ``params.proposed``.

Each field declares its unit and its allowed values in its own metadata (:func:`real`,
:func:`flag`, :func:`choice`); :func:`validate` and the dotted names (``proposed.k_p``) derive
from the tree. Parameters are validated on the host by :func:`validate` before any work starts;
invalid values raise :class:`ParameterError` naming the dotted field, the value and what is
allowed.
"""

from __future__ import annotations

import dataclasses
import enum
import math
from collections.abc import Iterator, Mapping, Sequence
from typing import Any, TypeAlias

import jax
import numpy as np

from lipmjax.core import stepping
from lipmjax.core.struct import Struct, pytree_dataclass
from lipmjax.runtime import export_cache

_INF = math.inf

# The type of a parameter leaf: a Python number as a default, a NumPy or JAX array once converted
# (:func:`as_arrays`) or batched (a leading batch axis), a tracer inside jit / vmap / grad.
Leaf: TypeAlias = jax.Array | np.ndarray | float | int | bool


def real(default: float | tuple = 0.0, unit: str = "-", low: float = -_INF, high: float = _INF,
         low_open: bool = False, high_open: bool = False) -> Any:
    """A real-valued traced leaf: its unit and allowed interval (open or closed ends; infinite
    ends are always open). A tuple default is a vector leaf (one array of that length)."""
    meta = {"kind": "real", "unit": unit, "range": (low, not low_open and low > -_INF,
                                                   high, not high_open and high < _INF)}
    if isinstance(default, tuple):
        values = default
        return dataclasses.field(default_factory=lambda: np.asarray(values, np.float64),
                                 metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def flag(default: bool = False) -> Any:
    """A boolean traced leaf (a sweep axis of true / false)."""
    return dataclasses.field(default=default, metadata={"kind": "flag", "unit": "bool"})


def choice(enum_cls: type[enum.IntEnum], default: enum.IntEnum) -> Any:
    """A categorical traced leaf: an int32 code of ``enum_cls``; configs and the CLI name its
    members in lower case (``landing.target = "regulator_zmp"``)."""
    return dataclasses.field(default=int(default),
                             metadata={"kind": "choice", "unit": "choice", "enum": enum_cls})


class LandingTarget(enum.IntEnum):
    """Where the swing foot is sent (``landing.target``)."""

    ICP = 0  # eq. (18): sat(ICP, F_R), the paper's rule
    REGULATOR_ZMP = 1  # pedi2: the rho = 0 regulator's ZMP, laterally at least nominal


@pytree_dataclass
class Robot(Struct):
    """The point-mass robot (mighty's numbers, docs/paper.md).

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

    mass: Leaf = real(5.531, "kg", low=0.0, low_open=True)
    z0: Leaf = real(0.26, "m", low=0.0, low_open=True)
    g: Leaf = real(9.8, "m/s^2", low=0.0, low_open=True)
    sole_half: Leaf = real((0.0495, 0.036), "m", low=0.0, low_open=True)
    foot_y: Leaf = real(0.042, "m", low=0.0, low_open=True)
    com_reach: Leaf = real(0.169, "m", low=0.0, low_open=True)


@pytree_dataclass
class Oscillator(Struct):
    """COM-ZMP oscillator of eqs. (5)-(8), one set of gains per horizontal axis (x, y).

    Attributes:
      q: (2,) [-] pole ratio q of eq. (6) for (x, y); lateral poles (1, 1.5) give q_y = 1.5.
      rho: (2,) [-] rho of eq. (7); 0 is the stability-maximised regulator (sagittal default),
        1 the harmonic limit cycle (lateral default, stepping in place).
      k: () [-] k of eq. (7).
      r: () [m] nominal half distance between the feet (eq. 7), the ZMP swing amplitude.
      com_ref: (2,) [m] world, the referential COM position (d_x, d_y) of eq. (6) (unless
        ``reference.recenter``).
    """

    q: Leaf = real((1.5, 1.5), low=0.0, low_open=True)
    rho: Leaf = real((0.0, 1.0), low=0.0)
    k: Leaf = real(1.0, low=0.0, low_open=True)
    r: Leaf = real(0.042, "m", low=0.0, low_open=True)
    com_ref: Leaf = real((0.0, 0.0), "m")


@pytree_dataclass
class Reference(Struct):
    """How the oscillator's referential COM (d_x, d_y) of eq. (6) is set.

    Attributes:
      recenter: () bool. False (the paper's reading, default): ``oscillator.com_ref``, fixed.
        True (pedi2, docs/paper.md): every tick d_y is the midpoint of the two soles and d_x the
        COM's own x, so a push that widens the stance moves the oscillation's centre for good.
    """

    recenter: Leaf = flag(False)


@pytree_dataclass
class Reach(Struct):
    """Reachable range F_R of the swing foot (eq. 18), relative to the pivot foot.

    Attributes:
      width_min: () [m] smallest lateral centre distance from the pivot foot (the nominal
        stance width 2 * foot_y: F_R's inner edge is the nominal foot position; it also keeps
        the soles apart, preventing self-collision).
      width_max: () [m] largest lateral centre distance (pedi2: out to 0.2 m from the
        reference, i.e. 0.242 m from a nominal pivot).
      length: () [m] fore-aft half range about the pivot foot (pedi2: +-0.2 m).
    """

    width_min: Leaf = real(0.084, "m", low=0.0)
    width_max: Leaf = real(0.242, "m", low=0.0, low_open=True)
    length: Leaf = real(0.2, "m", low=0.0)


@pytree_dataclass
class Swing(Struct):
    """What the legs allow a swing foot, whatever the controller asks (docs/paper.md, "Limits
    no controller can beat"): the plant enforces these bounds on the controller's foot
    references, and the ideal-controller limit (:mod:`lipmjax.core.limit`) assumes the same ones.

    Attributes:
      t_min: () [s] shortest time from lift-off to touchdown: a foot that has been in the air
        for less cannot land (it skims the floor, unloaded, until it may). 0.1 s, the time a
        foot needs to unload, clear the floor and land again; the paper's in-place steps take
        about 0.3 s.
      v_max: () [m/s] largest horizontal speed of the swing sole (the legs' joint speeds).
        1.6 m/s: a hobby-servo joint turns about 60 degrees in 0.1 s unloaded (10 rad/s), which
        at mighty's 0.31 m hip-to-sole moves the sole about 3 m/s; we assume about half of that
        under load. It lets the widest outward step from the nominal stance (0.158 m) land
        within t_min.
    """

    t_min: Leaf = real(0.1, "s", low=0.0)
    v_max: Leaf = real(1.6, "m/s", low=0.0, low_open=True)


@pytree_dataclass
class Landing(Struct):
    """The landing rule of the swing foot, both methods (docs/model.md, step 6).

    Attributes:
      target: () int32 :class:`LandingTarget`. ``icp`` (default): eq. (18), sat(ICP, F_R).
        ``regulator_zmp`` (pedi2): the desired ZMP of the rho = 0 regulator, eq. (6) with
        f = 1, x_d + (q + 1)(x - x_d + xd / zeta) per axis; laterally at least the nominal
        foot position d_y +- foot_y; no reachable range (the legs' reach still ends a rollout
        through the ``com_reach`` fall criterion).
    """

    target: Leaf = choice(LandingTarget, LandingTarget.ICP)


@pytree_dataclass
class Push(Struct):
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

    magnitude: Leaf = real(0.0, "N", low=0.0)
    duration: Leaf = real(0.0, "s", low=0.0)
    onset: Leaf = real(0.0, "s", low=0.0)
    direction: Leaf = real(90.0, "deg")
    toward_swing: Leaf = flag(False)


@pytree_dataclass
class Initial(Struct):
    """Initial COM state (feet start grounded at their nominal positions).

    Attributes:
      com_pos: (2,) [m] world, initial COM position (a small lateral offset starts the cycle).
      com_vel: (2,) [m/s] world, initial COM velocity.
    """

    com_pos: Leaf = real((0.0, 0.005), "m")
    com_vel: Leaf = real((0.0, 0.0), "m/s")


@pytree_dataclass
class FallCriteria(Struct):
    """Thresholds of the outcome stage (docs/falls.md).

    Attributes:
      regained_tol: () [-] cycle counted as regained at the end when the lateral oscillation
        radius gamma (eq. 8) is within this fraction of the limit-cycle radius gamma* of
        eq. (9) (for any rho, k; at rest, gamma (q+1)/r below it, when rho gives no cycle) and
        the last step is less than one cycle period old.
      step_lift: () [m] a touchdown counts as a step only if the swing sole rose above this
        height since it left the floor (a lift-and-reland of a few mm during a push is no
        step); a fifth of the nominal lift h = 0.025 m, above pedi2's 3 mm lift start.
      step_shift: () [m] a touchdown also counts as a step, whatever the lift height, when it
        puts the sole this far (horizontally) from where it left the floor: a low, wide
        step-out is a step; a reland in place is not. 0.02 m, a fifth of a nominal step width.
    """

    regained_tol: Leaf = real(0.1, low=0.0, low_open=True)
    step_lift: Leaf = real(0.005, "m", low=0.0)
    step_shift: Leaf = real(0.02, "m", low=0.0)


@pytree_dataclass
class Plant(Struct):
    """Optional terms of a rigid robot that the paper's point mass does not have (docs/model.md,
    "Plant terms"; :mod:`lipmjax.core.plant`). Point-mass backend only (the MJX backend has the
    real ones, and a rigid-body sweep that sets one is refused: ``Backend.ignores``). An optional section: ``Params().plant`` is None, the paper's model, whose
    program has no plant stage at all (so its tables stay bit for bit what they were); setting
    any ``plant.*`` leaf (``--set``, ``[params]``, a sweep axis) adds the section with its other
    terms at 0, which is off.

    Attributes:
      obs_tau: () [s] the controller sees an observer's COM state: the COM-ZMP model's own
        prediction (eqs. 1-2 with the commanded ZMP, no push) pulled toward the true state with
        this time constant, as the MJX backend's observer (``obs_tau_pos`` = ``obs_tau_vel``,
        0.2 s there). 0: the true COM state.
      track_omega: () [1/s] the servos' tracking of the observer's model: the realised ZMP is
        the commanded one plus the correction that makes the COM's error from the model decay
        with a double pole at -track_omega (kept in the support region;
        :func:`lipmjax.core.plant.tracking_gains`). Meaningful with ``obs_tau`` > 0 (with
        the true state observed there is no error). 0: no tracking.
      zmp_tau: () [s] time constant of a first-order lag of the realised ZMP behind the
        commanded one (kept in the support region). 0: the commanded ZMP, at once.
      push_height: () [m] height of the push's point of application above the COM (the MJX
        backend pushes the torso's COM, about 0.1 m above the whole-body COM); the COM then feels
        the force times 1 + push_height / z0. 0: the push acts at the COM.
      swing_mass: () [-] the swing leg's reaction: the fraction of the robot's mass that moves
        with the swing sole, near the floor (mighty's legs carry 2.43 of its 5.53 kg, and a
        leg's COM follows about half its sole's motion). The servos keep the whole body's COM
        on its model, so the ZMP must also pay for the sole's acceleration a: the body's ZMP is
        the realised one less swing_mass a / zeta^2, and where the support region cannot give
        that the COM feels it (:func:`lipmjax.core.plant.swing_shift`). 0: massless feet.
      swing_tau: () [s] time constant of the first-order lag through which the sole's
        commanded acceleration reaches the leg (the rigid leg follows its references through
        servos, not in one tick); the lag keeps the acceleration's integral, the momentum the
        leg exchanges. 0: the commanded sole's own acceleration. Meaningful with swing_mass > 0.
    """

    obs_tau: Leaf = real(0.0, "s", low=0.0, high=10.0)
    track_omega: Leaf = real(0.0, "1/s", low=0.0, high=1000.0)
    zmp_tau: Leaf = real(0.0, "s", low=0.0, high=10.0)
    push_height: Leaf = real(0.0, "m", low=0.0, high=1.0)
    swing_mass: Leaf = real(0.0, "-", low=0.0, high=0.5)
    swing_tau: Leaf = real(0.0, "s", low=0.0, high=10.0)


@jax.tree_util.register_pytree_node_class
class Gains(Mapping):
    """The gain sections of the stepping methods, by method name, in registry order (a pytree
    node: the names are static, the sections its children). ``Params().gains`` holds one
    section per registered method with gains (:func:`lipmjax.core.stepping.default_gains`);
    ``params.proposed`` is ``params.gains["proposed"]``."""

    __slots__ = ("_sections",)
    _sections: dict[str, Any]

    def __init__(self, sections: Mapping[str, Any] | None = None):
        object.__setattr__(self, "_sections", dict(
            stepping.default_gains() if sections is None else sections))

    def __getitem__(self, name: str) -> Any:
        return self._sections[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._sections)

    def __len__(self) -> int:
        return len(self._sections)

    def __setattr__(self, name: str, value: Any) -> None:
        raise dataclasses.FrozenInstanceError(f"cannot assign to field {name!r}")

    def __repr__(self) -> str:
        return f"Gains({self._sections!r})"

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Gains) and list(self.items()) == list(other.items())

    __hash__ = None  # type: ignore[assignment]  # (sections hold arrays)

    def replace(self, **changes: Any) -> Gains:
        unknown = set(changes) - set(self._sections)
        if unknown:
            raise ParameterError(f"no gain section {sorted(unknown)[0]!r}; sections: "
                                 f"{', '.join(self._sections) or 'none'}")
        return Gains({**self._sections, **changes})

    def tree_flatten(self) -> tuple[tuple, tuple[str, ...]]:
        return tuple(self._sections.values()), tuple(self._sections)

    @classmethod
    def tree_unflatten(cls, names: tuple[str, ...], sections: Sequence[Any]) -> Gains:
        return cls(dict(zip(names, sections, strict=True)))


export_cache.register(Gains)


@pytree_dataclass
class Params(Struct):
    """Everything one rollout needs; any numeric leaf may carry a batch axis.

    Attributes:
      robot, oscillator, reference, reach, swing, landing, push, initial, falls, plant: see
        their classes (``plant``: the optional rigid-robot terms, off by default).
      gains: :class:`Gains`, one section per registered stepping method with gains, read as
        attributes: ``params.previous`` (:class:`lipmjax.methods.previous.PreviousGains`),
        ``params.proposed`` (:class:`lipmjax.methods.proposed.ProposedGains`); their leaves are the
        dotted parameters ``previous.kp``, ``proposed.k_p``... They sit between ``landing`` and
        ``push`` in the pytree's leaf order.
      dt: () [s] control period (the paper: 0.01 s); the ZMP is held over it.
    """

    robot: Robot = dataclasses.field(default_factory=Robot)
    oscillator: Oscillator = dataclasses.field(default_factory=Oscillator)
    reference: Reference = dataclasses.field(default_factory=Reference)
    reach: Reach = dataclasses.field(default_factory=Reach)
    swing: Swing = dataclasses.field(default_factory=Swing)
    landing: Landing = dataclasses.field(default_factory=Landing)
    gains: Gains = dataclasses.field(default_factory=Gains)
    push: Push = dataclasses.field(default_factory=Push)
    initial: Initial = dataclasses.field(default_factory=Initial)
    falls: FallCriteria = dataclasses.field(default_factory=FallCriteria)
    plant: Plant | None = None  # optional (:data:`OPTIONAL`)
    dt: Leaf = real(0.01, "s", low=0.0, low_open=True)

    def __getattr__(self, name: str) -> Any:
        # a method's gain section by its name (only called when no field has the name)
        gains = self.__dict__.get("gains")
        if gains is not None and not name.startswith("__") and name in gains:
            return gains[name]
        known = ", ".join(gains) if gains is not None else "none"
        raise AttributeError(f"Params has no field or gain section {name!r} (gain sections: "
                             f"{known}; a method's section exists once the method is registered)")

    def replace(self, **changes: Any) -> Params:
        """A copy with fields and gain sections (by method name) replaced."""
        gains = {k: changes.pop(k) for k in list(changes) if k in self.gains}
        if gains:
            changes["gains"] = changes.get("gains", self.gains).replace(**gains)
        return dataclasses.replace(self, **changes)


# Optional sections of Params: None by default (no leaves, no stage in the program), created
# with their defaults when one of their leaves is set (:func:`set_by_name`).
OPTIONAL: dict[str, type] = {"plant": Plant}


def _full() -> Params:
    """Params with every optional section present: where the dotted names, their metadata and
    shapes are read from."""
    return Params(**{name: cls() for name, cls in OPTIONAL.items()})


class ParameterError(ValueError):
    """A parameter value is out of its allowed range, non-finite or unknown."""


def iter_fields(params: Params) -> Iterator[tuple[str, Any, dict]]:
    """Yield (dotted name, value, field metadata) for every leaf of ``params``, in pytree
    order."""

    def walk(obj: Any, prefix: str) -> Iterator[tuple[str, Any, dict]]:
        for f in dataclasses.fields(obj):
            if f.metadata.get("static"):  # pytree metadata, not a leaf (lipmjax.core.struct)
                continue
            value = getattr(obj, f.name)
            if value is None and f.name in OPTIONAL:  # an optional section left out
                continue
            if isinstance(value, Gains):  # the methods' sections, named after their methods
                for name, section in value.items():
                    yield from walk(section, f"{prefix}{name}.")
            elif dataclasses.is_dataclass(value):
                yield from walk(value, f"{prefix}{f.name}.")
            else:
                yield f"{prefix}{f.name}", value, {"kind": "real", **f.metadata}

    yield from walk(params, "")


def iter_leaves(params: Params) -> Iterator[tuple[str, Any]]:
    """Yield (dotted name, value) for every leaf of ``params``, in pytree order."""
    for name, value, _ in iter_fields(params):
        yield name, value


def leaf_names() -> list[str]:
    """Every dotted parameter name, e.g. ``proposed.k_p``."""
    return [name for name, _ in iter_leaves(_full())]


def field_meta(name: str) -> dict:
    """The metadata (kind, unit, range or enum) of the leaf at dotted ``name``."""
    for n, _, meta in iter_fields(_full()):
        if n == name:
            return meta
    raise ParameterError(_unknown(name))


def choice_names(meta: dict) -> list[str]:
    """The allowed names of a categorical leaf (lower case)."""
    return [m.name.lower() for m in meta["enum"]]


def describe(meta: dict) -> str:
    """What a leaf allows, in words (for error messages and docs)."""
    if meta["kind"] == "flag":
        return "true or false"
    if meta["kind"] == "choice":
        return "one of " + ", ".join(repr(n) for n in choice_names(meta))
    lo, lo_inc, hi, hi_inc = meta["range"]
    if lo == -_INF and hi == _INF:
        return "finite"
    if hi == _INF:
        return f"{'>=' if lo_inc else '>'} {lo:g}"
    if lo == -_INF:
        return f"{'<=' if hi_inc else '<'} {hi:g}"
    return f"in {'[' if lo_inc else '('}{lo:g}, {hi:g}{']' if hi_inc else ')'}"


def encode(name: str, value: Any, meta: dict | None = None) -> Any:
    """A config or CLI value as the leaf's value: a categorical leaf's name (or a list of
    names) becomes its int code; anything else passes unchanged. Raises ParameterError for an
    unknown name."""
    meta = meta if meta is not None else field_meta(name)
    if meta["kind"] != "choice":
        return value
    names = choice_names(meta)

    def one(v):
        if isinstance(v, str):
            if v.lower() not in names:
                raise ParameterError(f"parameter '{name}' = {v!r}: must be {describe(meta)}")
            return names.index(v.lower())
        return v

    if isinstance(value, (list, tuple, np.ndarray)) and np.asarray(value).dtype.kind in "OU":
        return np.asarray([one(v) for v in value], np.int64)
    return one(value)


def decode(name: str, codes: Any) -> Any:
    """The inverse of :func:`encode` for a categorical leaf: codes -> names (arrays of str)."""
    meta = field_meta(name)
    if meta["kind"] != "choice":
        return codes
    return np.asarray(choice_names(meta), dtype=object)[np.asarray(codes, np.int64)]


def field_shape(name: str) -> tuple[int, ...]:
    """The shape of one (unbatched) value of the leaf at dotted ``name``: ``()`` for a
    scalar, ``(2,)`` for a vector such as ``robot.sole_half`` (the shape of its default)."""
    for n, value, _ in iter_fields(_full()):
        if n == name:
            return np.shape(value)
    raise ParameterError(_unknown(name))


def _shape_text(shape: tuple[int, ...]) -> str:
    return "a scalar (one number)" if shape == () else f"a list of {shape[0]} numbers"


def _check_shape(name: str, value: Any, shape: tuple[int, ...], batched: bool) -> None:
    """``value`` has the leaf's ``shape`` (``batched``: after any leading batch axes)."""
    try:
        got = np.shape(value)
    except ValueError:  # a ragged list
        raise ParameterError(f"parameter '{name}' = {value!r}: must be "
                             f"{_shape_text(shape)}") from None
    ok = got[len(got) - len(shape):] == shape if batched else got == shape
    if not ok:
        given = ("a scalar" if got == () else f"{got[-1]} value{'s' if got[-1] != 1 else ''}"
                 if len(got) == 1 else f"an array of shape {got}")
        raise ParameterError(f"parameter '{name}' = {_shown(value)}: must be "
                             f"{_shape_text(shape)}, got {given}")


def _shown(value: Any) -> str:
    arr = np.asarray(value)
    return repr(arr.tolist()) if arr.ndim else repr(value)


def _check(name: str, value: Any, meta: dict) -> None:
    kind = meta.get("kind", "real")
    arr = np.asarray(value)
    if arr.dtype.kind in "OUS" and kind != "choice":
        raise ParameterError(f"parameter '{name}' = {_shown(value)}: must be "
                             + ("true or false" if kind == "flag" else "a number"))
    if kind == "flag":
        if arr.dtype != np.bool_ and not (arr.dtype.kind in "iuf" and np.all(np.isin(arr, (0, 1)))):
            raise ParameterError(f"parameter '{name}' = {value!r}: must be true or false")
        return
    if kind == "choice":
        n = len(meta["enum"])
        if arr.dtype.kind not in "iu" and not (arr.dtype.kind == "f" and np.all(arr == np.round(arr))):
            raise ParameterError(f"parameter '{name}' = {value!r}: must be {describe(meta)}")
        bad = (arr < 0) | (arr >= n)
        if bad.any():
            raise ParameterError(f"parameter '{name}' = {arr[bad].flat[0]!r}: must be "
                                 f"{describe(meta)} (codes 0..{n - 1})")
        return
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise ParameterError(f"parameter '{name}' = {value!r}: must be a number") from err
    bad = ~np.isfinite(arr)
    if bad.any():
        raise ParameterError(
            f"parameter '{name}' = {arr[bad].flat[0]!r}: must be finite (no NaN or inf)")
    lo, lo_inc, hi, hi_inc = meta.get("range", (-_INF, False, _INF, False))
    ok = (arr >= lo if lo_inc else arr > lo) & (arr <= hi if hi_inc else arr < hi)
    if not ok.all():
        raise ParameterError(f"parameter '{name}' = {arr[~ok].flat[0]:g}: must be "
                             f"{describe(meta)}")


def validate(params: Params, batched: bool = False) -> Params:
    """Check every leaf on the host against its field's metadata; raise
    :class:`ParameterError` on the first bad one.

    Each leaf must have its field's shape (``()``, or ``(2,)`` for a vector field such as
    ``robot.sole_half``: the shape of its default); ``batched``: leaves may carry leading batch
    axes in front of it, and every element must satisfy the range. Returns ``params``
    unchanged so it can be chained. Every entry point (``rollout``, ``sweep``, ``tune``,
    ``replay``, ``--params`` files, ``[params]`` tables) validates through this function and
    :func:`check_model`.
    """
    shapes = {n: np.shape(v) for n, v, _ in iter_fields(_full())}
    for name, value, meta in iter_fields(params):
        if name in shapes:  # a field of Params (not of an extension such as MjxParams)
            _check_shape(name, value, shapes[name], batched)
        _check(name, value, meta)
    _check_relations(params)
    return params


# Ticks of the control period per step of the unpushed cycle (half its period, pi / (zeta
# sqrt(q_y))) below which a model is refused. Measured with the defaults (0.418 s per step,
# 25 s unpushed): both methods step without falling up to dt = 0.05 s (8.4 ticks per step), the
# previous method falls at dt = 0.06 s (7 ticks) and both by 0.08 s (5 ticks); 10 keeps a margin
# over the 8.4 measured, and the paper's 0.01 s gives 42.
MIN_TICKS_PER_STEP = 10


def step_time(params: Params) -> float:
    """[s] one step of the unpushed stepping cycle: half the harmonic period 2 pi / (zeta
    sqrt(q_y)) of eq. (6) (:func:`lipmjax.core.oscillator.limit_cycle_period`), zeta = sqrt(g / z0)."""
    zeta = math.sqrt(float(params.robot.g) / float(params.robot.z0))
    return math.pi / (zeta * math.sqrt(float(np.asarray(params.oscillator.q)[1])))


def check_model(params: Params, horizon: float, horizon_name: str) -> Params:
    """Refuse a valid set of values whose model is meaningless for a rollout of ``horizon``
    seconds (``horizon_name``: where the horizon comes from, e.g. ``--horizon``): a control
    period too long for the dynamics (fewer than :data:`MIN_TICKS_PER_STEP` ticks per step of
    the unpushed cycle, :func:`step_time`), or no steady stepping cycle within the horizon (the
    lateral oscillator has a limit cycle, eq. (9), but one step of it is longer than the
    horizon: no step could be taken). Unbatched ``params`` (each value of a sweep axis is checked alone);
    raises :class:`ParameterError`; every command calls it after :func:`validate`."""
    step = step_time(params)
    dt = float(params.dt)
    causes = (f"robot.z0 = {float(params.robot.z0):g} m, robot.g = {float(params.robot.g):g} "
              f"m/s^2, oscillator.q[1] = {float(np.asarray(params.oscillator.q)[1]):g}")
    if dt * MIN_TICKS_PER_STEP > step:
        raise ParameterError(
            f"parameter 'dt' = {dt:g}: control period too long for the dynamics: a step of the "
            f"unpushed cycle lasts {step:.3g} s ({causes}), and must span at least "
            f"{MIN_TICKS_PER_STEP} control periods; dt must be <= {step / MIN_TICKS_PER_STEP:.3g} s")
    rho_y = float(np.asarray(params.oscillator.rho)[1])
    has_cycle = rho_y > math.exp(-float(params.oscillator.k))
    if has_cycle and step > horizon:
        raise ParameterError(
            f"no steady stepping cycle within {horizon_name} = {horizon:g} s: a step of the "
            f"unpushed cycle, pi / (zeta sqrt(q_y)), lasts {step:.3g} s ({causes}), longer "
            "than the horizon, so no step could be taken; raise the horizon or change those "
            "parameters")
    return params


def check_value(name: str, value: Any) -> None:
    """Check one unbatched value of the leaf at dotted ``name`` (shape, dtype, range: the
    field checks of :func:`validate`, without the relations between fields)."""
    meta = field_meta(name)
    _check_shape(name, value, field_shape(name), batched=False)
    _check(name, value, meta)


def getattr_path(params: Params, name: str) -> Any:
    """The value of the leaf at dotted ``name``."""
    obj: Any = params
    for part in name.split("."):
        nxt = getattr(obj, part)
        if nxt is None and isinstance(obj, Params) and part in OPTIONAL:
            nxt = OPTIONAL[part]()  # an optional section left out: its defaults
        obj = nxt
    return obj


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


def _unknown(name: str) -> str:
    import difflib

    names = leaf_names()
    close = difflib.get_close_matches(name, names, n=1)
    hint = f" (did you mean '{close[0]}'?)" if close else ""
    return f"unknown parameter '{name}'{hint}; known: {', '.join(names)}"


def set_by_name(params: Params, name: str, value: Any) -> Params:
    """Return ``params`` with the leaf at dotted ``name`` replaced by ``value`` (a categorical
    leaf also takes its member's name, :func:`encode`)."""
    meta = field_meta(name)
    value = encode(name, value, meta)
    if isinstance(value, (list, tuple)):
        # one (n,) leaf, not a pytree of n leaves
        value = np.asarray(value, dtype=np.float64 if meta["kind"] == "real" else None)
    return _replace_path(params, name.split("."), value)


def _replace_path(obj: Any, path: list[str], value: Any) -> Any:
    head, rest = path[0], path[1:]
    section = getattr(obj, head)
    if section is None and isinstance(obj, Params) and head in OPTIONAL:
        section = OPTIONAL[head]()  # an optional section, added with its defaults
    new = _replace_path(section, rest, value) if rest else value
    return obj.replace(**{head: new})


def as_arrays(params: Params, dtype: Any = None) -> Params:
    """Every leaf as a JAX array: reals in ``dtype`` (default: JAX's default float), flags as
    bool, choices as int32 (from each field's metadata; a field without a kind, as in
    ``lipmjax.backends.mjx.MjxParams``, is real). Static fields are pytree metadata, not leaves."""
    import jax
    import jax.numpy as jnp

    dtype = dtype or jnp.zeros(()).dtype
    kinds = {"real": dtype, "flag": bool, "choice": jnp.int32}
    leaves = [jnp.asarray(value, kinds[meta.get("kind", "real")])
              for _, value, meta in iter_fields(params) if not meta.get("static")]
    return jax.tree_util.tree_unflatten(jax.tree_util.tree_structure(params), leaves)


def stack(params_seq: Sequence[Params], dtype: Any = None) -> Params:
    """One batched Params from several: every leaf (:func:`as_arrays`) stacked along a new
    leading axis, for ``jax.vmap`` with ``in_axes=0`` (e.g. :func:`lipmjax.backends.mjx.rollout_batch`)."""
    import jax
    import jax.numpy as jnp

    trees = [as_arrays(p, dtype) for p in params_seq]
    return jax.tree_util.tree_map(lambda *xs: jnp.stack(xs), *trees)
