"""The push axes of a sweep: one spec per axis, the one place that says what an axis is.

Each :class:`PushAxis` gives the name, the unit, the label maps draw, its role (the push's
strength, duration, timing or direction: a sweep gives exactly one axis of each required role),
the interval its values must lie in, and the parameter leaf its column becomes. The config
(validation), the scenario grid, the runner (parameter leaves), boundary mode (cell keys), the
report and the model gap (which column is the strength, which the timing) and the plots
(labels) all read this table. Any :class:`~lipmjax.core.params.Params` leaf is an axis too, by its
dotted name (its range is in its own field, lipmjax/core/params.py); this table is for the push.
NumPy only: no JAX, so plotting may import it.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

STRENGTH, DURATION, TIMING, DIRECTION = "strength", "duration", "timing", "direction"
# role -> (required, what a sweep must give)
ROLES = {STRENGTH: True, DURATION: True, TIMING: True, DIRECTION: False}


@dataclasses.dataclass(frozen=True)
class PushAxis:
    """One push axis.

    Attributes:
      name: the axis and result-table column name.
      unit: SI unit ("-" for none).
      label: the label of a map axis.
      role: STRENGTH, DURATION, TIMING or DIRECTION (one axis per role).
      low, high: values must be >= low and < high (None: unbounded on that side).
      leaf: the :class:`~lipmjax.core.params.Params` leaf the column becomes, or None when the
        runner derives the leaf (impulse -> magnitude, onset_phase -> onset, per method).
    """

    name: str
    unit: str
    label: str
    role: str
    low: float | None = None
    high: float | None = None
    leaf: str | None = None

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


AXES: dict[str, PushAxis] = {a.name: a for a in (
    PushAxis("magnitude", "N", "push magnitude [N]", STRENGTH, low=0.0, leaf="push.magnitude"),
    PushAxis("impulse", "N s", "push impulse [N s]", STRENGTH, low=0.0),
    PushAxis("duration", "s", "push duration [s]", DURATION, low=0.0, leaf="push.duration"),
    PushAxis("onset", "s", "push onset [s]", TIMING, low=0.0, leaf="push.onset"),
    PushAxis("onset_phase", "-", "push onset [phase of the step cycle]", TIMING, low=0.0,
             high=1.0),
    PushAxis("direction", "deg", "push direction", DIRECTION, leaf="push.direction"),
)}
PUSH_AXES = tuple(AXES)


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
    derived = [n for n in names if AXES[n].leaf is None]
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
