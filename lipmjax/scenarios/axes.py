"""The push axes of a sweep: one row per axis, the one place that says what an axis is.

Each :class:`PushAxis` gives the name, the unit, the label maps draw, the meaning its result
column documents, its role (the push's strength, duration, timing or direction: a sweep gives
exactly one axis of each required role), the interval its values must lie in, the rules it
imposes on the other axes, and how its values become :class:`~lipmjax.core.params.Params`
leaves (:meth:`PushAxis.leaves`: directly, or derived, e.g. impulse -> ``push.magnitude`` with
the duration, onset_phase -> ``push.onset`` with each method's cycle). The config checks (sweep
and tune alike, :func:`check_push_axes`), the scenario grid and its result columns, the chunks'
leaves (host and device), the column descriptions (``docs/columns.md``), boundary mode, the
report, the model gap and the plots all read this table; a new axis is one :func:`register`
call (tests/test_contributing.py adds one). Any :class:`~lipmjax.core.params.Params` leaf is an
axis too, by its dotted name (its range is in its own field); this table is for the push.
NumPy only: no JAX, so plotting may import it.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any

import numpy as np

STRENGTH, DURATION, TIMING, DIRECTION = "strength", "duration", "timing", "direction"
# role -> (required, what a sweep must give)
ROLES = {STRENGTH: True, DURATION: True, TIMING: True, DIRECTION: False}
REQUIRED = tuple(role for role, required in ROLES.items() if required)


@dataclasses.dataclass(frozen=True)
class LeafContext:
    """What an axis may need to turn its values into leaves.

    Attributes:
      base: the sweep's base :class:`~lipmjax.core.params.Params` (e.g. the robot's mass).
      cycle_start, period: [s] the method's unpushed stepping cycle (onset phases).
    """

    base: Any
    cycle_start: float = 0.0
    period: float = 0.0


@dataclasses.dataclass(frozen=True)
class PushAxis:
    """One push axis.

    Attributes:
      name: the axis and result-table column name.
      unit: SI unit ("-" for none).
      label: the label of a map axis.
      role: STRENGTH, DURATION, TIMING or DIRECTION (one axis per role).
      meaning: what its result column holds (``docs/columns.md``).
      low, high: values must be >= low and < high (None: unbounded on that side).
      leaf: the :class:`~lipmjax.core.params.Params` leaf its values set (the identity: the
        value is the leaf), or None where :attr:`derive` computes the leaves.
      uses: the other axes its leaves depend on (impulse: duration), given to :attr:`derive`
        after its own values, in this order.
      derive: ``derive(ctx, values, *used) -> {leaf: values}`` (float64 NumPy arrays, or bool),
        elementwise over broadcast arrays; ``ctx`` a :class:`LeafContext`.
      absent: the leaves a sweep without an axis of this role gets (only for a role that is
        not required: the direction).
      positive: axes whose values must be > 0 when this axis is swept (impulse: duration).
      before_horizon: its values are absolute times that must lie before the horizon.
      per_method: its leaves depend on the method's cycle (:class:`LeafContext` cycle_start,
        period), so the value column is resolved per method (onset_phase -> onset).
      tables: the tables its column appears in (:mod:`lipmjax.io.columns`).
    """

    name: str
    unit: str
    label: str
    role: str
    meaning: str = ""
    low: float | None = None
    high: float | None = None
    leaf: str | None = None
    uses: tuple[str, ...] = ()
    derive: Callable[..., dict[str, np.ndarray]] | None = None
    absent: dict[str, Any] | None = None
    positive: tuple[str, ...] = ()
    before_horizon: bool = False
    per_method: bool = False
    tables: tuple[str, ...] = ("results", "gap")

    def leaves(self, ctx: LeafContext, values, *used) -> dict[str, np.ndarray]:
        """The Params leaves of ``values`` of this axis (and of the axes it :attr:`uses`)."""
        if self.derive is not None:
            return self.derive(ctx, values, *used)
        assert self.leaf is not None  # (register: an axis without derive has a leaf)
        return {self.leaf: values}

    def check(self, value) -> str | None:
        """Why ``value`` is not allowed on this axis, or None."""
        if self.role == DIRECTION:
            if isinstance(value, str):
                return None if value == "toward_swing" else "must be degrees or 'toward_swing'"
        if isinstance(value, (str, bool)):
            return "must be a number"
        if not math.isfinite(value):
            return "must be finite"
        if self.low is not None and value < self.low:
            return f"must be >= {self.low:g}"
        if self.high is not None and value >= self.high:
            return f"must be < {self.high:g}"
        return None

    def first_out_of_bounds(self, values: np.ndarray) -> int | None:
        """The index of the first of the finite numbers ``values`` that :meth:`check` refuses
        (``low`` / ``high``), or None: the check of a ``{start, stop, num}`` range without a
        Python loop over its values."""
        bad = np.zeros(values.shape, bool)
        if self.low is not None:
            bad |= values < self.low
        if self.high is not None:
            bad |= values >= self.high
        return int(np.argmax(bad)) if bad.any() else None


def _direction(ctx: LeafContext, values) -> dict[str, np.ndarray]:
    """'toward_swing' -> the lateral rule (and 90 degrees, unused); degrees as given."""
    col = np.asarray(values).astype(str)
    toward = col == "toward_swing"
    # degrees per distinct direction (a handful), not per value
    uniques, codes = np.unique(col, return_inverse=True)
    degrees = np.array([90.0 if u == "toward_swing" else float(u) for u in uniques], np.float64)
    return {"push.direction": degrees[codes.reshape(col.shape)], "push.toward_swing": toward}


_BUILT_IN = (
    PushAxis("magnitude", "N", "push magnitude [N]", STRENGTH, "push force magnitude",
             low=0.0, leaf="push.magnitude", tables=("results", "gap", "rollout")),
    PushAxis("impulse", "N s", "push impulse [N s]", STRENGTH,
             "push impulse magnitude * duration (the grid value; see impulse_delivered)",
             low=0.0, uses=("duration",), positive=("duration",), tables=("results", "gap", "rollout"),
             derive=lambda ctx, impulse, duration: {"push.magnitude": impulse / duration}),
    PushAxis("duration", "s", "push duration [s]", DURATION, "push duration", low=0.0,
             leaf="push.duration", tables=("results", "summary", "boundary", "gap", "rollout")),
    PushAxis("onset", "s", "push onset [s]", TIMING,
             "push onset, nominal (without jitter): the axis value, or cycle_start + "
             "onset_phase * period", low=0.0, leaf="push.onset", before_horizon=True,
             tables=("results", "summary", "boundary", "gap", "rollout")),
    PushAxis("onset_phase", "-", "push onset [phase of the step cycle]", TIMING,
             "push onset as a phase in [0, 1) of the unpushed stepping cycle (docs/sweeps.md, "
             "'Onsets as a phase')", low=0.0, high=1.0, per_method=True,
             tables=("results", "summary", "boundary", "gap"),
             derive=lambda ctx, phase: {"push.onset": ctx.cycle_start + phase * ctx.period}),
    PushAxis("direction", "deg", "push direction", DIRECTION,
             "push direction, degrees from +x toward +y, or 'toward_swing' (lateral, from the "
             "pivot foot toward the swing foot at the onset)", derive=_direction,
             tables=("results", "boundary", "gap", "rollout"),
             absent={"push.direction": 90.0, "push.toward_swing": True}),
)

# the registry, by name, built-ins first (:func:`register` adds one)
AXES: dict[str, PushAxis] = {a.name: a for a in _BUILT_IN}
# the built-in axes' names (the columns every result table has)
PUSH_AXES = tuple(AXES)


def register(axis: PushAxis, replace: bool = False) -> PushAxis:
    """Add a push axis (a plug-in, a test); a taken name is an error unless ``replace``. Its
    role must be one of :data:`ROLES`; an axis without ``leaf`` needs ``derive``."""
    if axis.role not in ROLES:
        raise ValueError(f"push axis {axis.name!r}: role {axis.role!r} is not one of "
                         f"{', '.join(ROLES)}")
    if (axis.leaf is None) == (axis.derive is None):
        raise ValueError(f"push axis {axis.name!r}: give exactly one of leaf and derive")
    if axis.name in AXES and not replace and AXES[axis.name] is not axis:
        raise ValueError(f"a push axis named {axis.name!r} is already registered")
    unknown = [u for u in axis.uses if u not in AXES]
    if unknown:
        raise ValueError(f"push axis {axis.name!r} uses unknown axes {unknown}")
    AXES[axis.name] = axis
    return axis


def unregister(name: str) -> None:
    """Remove a registered push axis that is not built in (tests, plug-ins)."""
    if name in PUSH_AXES:
        raise ValueError(f"push axis {name!r} is built in")
    AXES.pop(name, None)


def names() -> tuple[str, ...]:
    """The registered push axes, built-ins first."""
    return tuple(AXES)


def leaves_of(ctx: LeafContext, columns: dict[str, Any]) -> dict[str, np.ndarray]:
    """The push leaves of a set of scenarios given as columns by axis name (every push axis
    of a sweep, each an array of one value per scenario; the absent roles' defaults
    broadcast): in the order duration, strength, timing, direction."""
    out: dict[str, np.ndarray] = {}
    for role in (DURATION, STRENGTH, TIMING, DIRECTION):
        given = [n for n in of_role(role) if n in columns]
        if given:
            axis = AXES[given[0]]
            out.update(axis.leaves(ctx, columns[axis.name], *(columns[u] for u in axis.uses)))
        else:
            for spec in AXES.values():
                if spec.role == role and spec.absent is not None:
                    out.update({k: np.asarray(v) for k, v in spec.absent.items()})
                    break
    return out


def check_push_axes(where: str, axes: dict[str, list], horizon: float, horizon_name: str,
                    required: tuple[str, ...] = REQUIRED) -> None:
    """The checks every set of pushes gets (a sweep's ``[axes]``, a tuning config's ``[train]``
    / ``[heldout]``): exactly one axis of each required role (at most one of the others),
    values in each axis's interval, the rules between axes (:attr:`PushAxis.positive`) and
    the horizon (:attr:`PushAxis.before_horizon`). ``axes``: the push axes given, by name,
    with their values. Raises ValueError naming ``where``, the axis, the value and what is
    allowed."""
    for role in ROLES:
        given = [n for n in of_role(role) if n in axes]
        options = " or ".join(f"'{n}' [{AXES[n].unit}]" for n in of_role(role))
        if len(given) > 1 or (role in required and not given):
            raise ValueError(f"{where}: give exactly one {role} axis: {options}")
    for name, values in axes.items():
        spec = AXES[name]
        if len(values) == 0:
            raise ValueError(f"{where}.{name} = []: must hold at least one value")
        for v in values:
            why = spec.check(v)
            if why:
                shown = f"{v:g}" if isinstance(v, float) else repr(v)
                raise ValueError(f"{where}.{name} value {shown}: {why}")
    for name in axes:
        for other in AXES[name].positive:
            if other in axes and min(axes[other]) <= 0:
                raise ValueError(f"{where}.{other}: must be > 0 when the pushes are given in "
                                 f"{name}")
        if AXES[name].before_horizon and max(axes[name]) >= horizon:
            raise ValueError(f"{where}.{name} value {max(axes[name]):g}: must be before "
                             f"{horizon_name} = {horizon:g} s")


def of_role(role: str) -> tuple[str, ...]:
    """The axes of a role, e.g. ("magnitude", "impulse") for STRENGTH."""
    return tuple(a.name for a in AXES.values() if a.role == role)


def axis_for(role: str, columns) -> str:
    """Which axis of ``role`` a sweep (its axes, or a result table's columns) uses: the
    swept one, or for a table that holds both (strength: magnitude and impulse are both
    columns), the first the sweep gave (impulse if it is a column of its own config)."""
    names = [n for n in of_role(role) if n in columns]
    if not names:
        raise KeyError(f"no {role} axis among {sorted(columns)}")
    # a table holds magnitude and impulse (and onset with onset_phase): the derived one wins
    derived = [n for n in names if AXES[n].derive is not None and AXES[n].role != DIRECTION]
    return derived[0] if derived else names[0]


def label(name: str) -> str:
    """The map label of an axis (its name if it is a parameter axis)."""
    return AXES[name].label if name in AXES else name


def default_maps(cfg) -> list[dict]:
    """The maps a sweep draws when its config names none (``[plot] maps``): strength x
    duration, and timing x strength where the sweep has more than one onset."""
    strength = axis_for(STRENGTH, cfg.axes)
    onset = axis_for(TIMING, cfg.axes)
    maps = [{"x": strength, "y": "duration", "where": {}}]
    if len(cfg.axis_values(onset)) > 1:
        maps.append({"x": onset, "y": strength, "where": {}})
    return maps
