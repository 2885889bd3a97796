"""Sweep configs: TOML files validated with pydantic before any compute.

Every error names the key, the value and what is allowed; unknown keys get a did-you-mean.
See ``sweeps/*.toml`` and docs/sweeps.md for the format.
"""

from __future__ import annotations

import copy
import difflib
import functools
import hashlib
import json
import math
import tomllib
from pathlib import Path
from typing import Any, Literal, get_args

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from lipmjax import backends
from lipmjax.core import stepping
from lipmjax.core.params import (
    ParameterError,
    Params,
    check_model,
    check_value,
    describe,
    encode,
    field_meta,
    field_shape,
    getattr_path,
    iter_leaves,
    leaf_names,
    set_by_name,
    validate,
)
from lipmjax.core.push import PUSH_FIT_TOL
from lipmjax.methods import names
from lipmjax.runtime.usage import set_text
from lipmjax.scenarios import axes as axes_table
from lipmjax.scenarios.slices import SLICE_RTOL


class ConfigError(ValueError):
    """A sweep config (file, key or --set override) is invalid."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True)


class Range(_Strict):
    """``{start, stop, num}``: ``num`` evenly spaced values from start to stop inclusive."""

    start: float
    stop: float
    num: int = Field(ge=1, le=1_000_000)

    def values(self) -> list[float]:
        return self.array().tolist()

    def array(self) -> np.ndarray:
        """The values as float64 (``start + i * step``, the same IEEE operations as Python's
        floats: equal to the list, bit for bit), built without a Python loop (a range may hold
        a million values)."""
        if self.num == 1:
            return np.array([self.start])
        step = (self.stop - self.start) / (self.num - 1)
        return self.start + np.arange(self.num, dtype=np.float64) * step


AxisValues = Range | list[bool | float | str]


# the [sweep] keys that switch a backend's own physics or controller (its sweep_params), and how
# a map's title names them when on
SWITCHES = {"limits": "robot's limits on", "push_estimate": "push estimator on"}


def switches_text(sweep: Any) -> list[str]:
    """The titles' words for the switches that are on in ``sweep`` (a :class:`SweepSection`
    or a manifest's ``config["sweep"]`` dict)."""
    get = sweep.get if isinstance(sweep, dict) else (lambda k: getattr(sweep, k, False))
    return [text for key, text in SWITCHES.items() if get(key)]


class SweepSection(_Strict):
    name: str = Field(min_length=1)
    methods: list[str] = Field(min_length=1, description="stepping methods by registered name "
                               "(lipmjax.methods: previous, proposed, ...)")
    backend: str = Field("point_mass", description="simulation backend by registered name "
                         "(lipmjax.backends: point_mass, mjx, ...)")
    engine: Literal["auto", "xla", "triton"] = Field(
        "auto", description="point-mass rollout engine (lipmjax.backends.point_mass.batched_rollout): "
        "'xla' vmap(lax.scan) anywhere, 'triton' one kernel per chunk on CUDA GPUs (float32), "
        "'auto' triton on CUDA GPUs for float32 sweeps and xla otherwise")
    horizon: float = Field(gt=0.0, description="simulated time per scenario [s]")
    output: str = Field(min_length=1)
    seed: int = Field(0, ge=0)
    replicas: int = Field(1, ge=1, le=1000)
    chunk_size: int = Field(0, ge=0, description="scenarios per chunk; 0 = sized to the device")
    settle: float = Field(2.0, ge=0.0, description="[s] reference time for onset_phase")
    x64: bool = False
    table: Literal["scenarios", "cells"] = Field(
        "scenarios", description="'scenarios': one row per scenario in results.parquet; "
        "'cells': per map cell (scenario of the axes' product, over its replicas) counts and "
        "means reduced on the device, cells.parquet only (host memory and output size "
        "independent of the replicas)")
    memory_check: bool = Field(
        True, description="refuse a sweep whose estimated host memory or output size exceeds "
        "what the machine has, before any work (false: run anyway)")
    limits: bool = Field(
        False, description="backends that model them only (mjx): the robot's limits on (joint "
        "ranges, effort limits and the LEG_COLLISION criterion, "
        "lipmjax.backends.mjx.MjxParams.with_limits(); docs/mjx.md)")
    push_estimate: bool = Field(
        False, description="backends that have one only (mjx): the controller estimates the "
        "external force from its sensors and its COM-ZMP reference model integrates it "
        "(lipmjax.backends.mjx.MjxParams.push_estimate; docs/mjx.md)")

    @property
    def backend_switches(self) -> tuple[bool, ...]:
        """The backend's own static switches (:data:`SWITCHES`: ``limits``, ``push_estimate``):
        each setting is a program of its own, so compiled-program keys take this tuple whole."""
        return tuple(bool(getattr(self, key)) for key in SWITCHES)

    @field_validator("methods")
    @classmethod
    def _unique(cls, v):

        for name in v:
            if name not in names():
                close = difflib.get_close_matches(name, names(), n=1)
                hint = f" (did you mean '{close[0]}'?)" if close else ""
                raise ValueError(f"unknown stepping method '{name}'{hint}; registered: "
                                 f"{', '.join(names())}")
        if len(set(v)) != len(v):
            raise ValueError(f"methods {v} lists a method twice")
        return v

    @field_validator("backend")
    @classmethod
    def _backend(cls, v):
        if v not in backends.names():
            raise ValueError(f"unknown backend {v!r}; allowed: "
                             f"{', '.join(repr(n) for n in backends.names())}")
        return v

    @model_validator(mode="after")
    def _engine(self):
        spec = backends.get(self.backend)
        if self.engine not in ("auto", *spec.engines):
            raise ValueError(f"engine '{self.engine}' does not run backend '{self.backend}' "
                             f"(its engines: {', '.join(spec.engines)}; or 'auto')")
        if self.limits and not spec.limits:
            raise ValueError(f"limits = true: backend '{self.backend}' models no robot limits "
                             "(set sweep.limits = false)")
        if self.push_estimate and not spec.push_estimate:
            raise ValueError(f"push_estimate = true: backend '{self.backend}' has no push "
                             "estimator (its controller sees the true state; set "
                             "sweep.push_estimate = false)")
        if self.engine == "triton" and self.x64:
            raise ValueError("engine 'triton' runs float32 only, and x64 = true (use engine "
                             "'auto' or 'xla'; 'auto' runs float64 sweeps with xla)")
        return self


class Jitter(_Strict):
    """Replica jitter (standard deviations, seeded by ``sweep.seed``)."""

    com_pos: float = Field(0.0, ge=0.0, le=0.01, description="[m] initial COM, per axis")
    onset: float = Field(0.0, ge=0.0, le=0.05, description="[s] push onset")


class MapSpec(_Strict):
    x: str
    y: str
    where: dict[str, float | str] = {}


FigureFormat = Literal["png", "pdf", "svg"]
FIGURE_FORMATS = get_args(FigureFormat)


class Plot(_Strict):
    maps: list[MapSpec] = []
    formats: list[FigureFormat] = Field(
        ["png"], description="file formats of every figure of the report (PDF opt-in: it "
        "doubled the report's time); [] writes the tables and summary.csv only (draw later with "
        "`lipmjax plot DIR --formats png,pdf`)")

    @field_validator("formats")
    @classmethod
    def _unique_formats(cls, v):
        if len(set(v)) != len(v):
            raise ValueError(f"formats {v} lists a format twice")
        return v


class Boundary(_Strict):
    """Boundary mode: largest recoverable magnitude per (duration, onset, direction)."""

    enabled: bool = False
    magnitude_max: float = Field(200.0, gt=0.0)
    iterations: int = Field(12, ge=1, le=40)


class Sensitivity(_Strict):
    """One-at-a-time parameter scans (``[sensitivity.gains]``): each listed parameter takes
    each of its values alone, every other one at its ``[params]`` value; the ``[axes]``
    product runs for each such setting and once for the base setting. Rows name the varied
    parameter in the column ``varied`` ("base" for the base setting)."""

    gains: dict[str, list[float]] = {}


class SweepConfig(_Strict):
    sweep: SweepSection
    axes: dict[str, AxisValues]
    params: dict[str, Any] = {}
    jitter: Jitter = Jitter()
    plot: Plot = Plot()
    boundary: Boundary = Boundary()
    sensitivity: Sensitivity = Sensitivity()

    @model_validator(mode="after")
    def _check(self):
        _check_axes(self)
        _check_backend_params(self)
        return self

    # -- derived ----------------------------------------------------------------------------
    def axis_values(self, name: str) -> list:
        spec = self.axes[name]
        return spec.values() if isinstance(spec, Range) else list(spec)

    def param_axes(self) -> list[str]:
        """The parameters a sweep batches: its parameter axes and its sensitivity gains."""
        return [a for a in self.axes if a not in axes_table.AXES] + list(self.sensitivity.gains)

    def settings(self) -> list[tuple[str, dict]]:
        """The sensitivity settings: ("base", {}) and (name, {name: value}) per value."""
        if not self.sensitivity.gains:
            return [("base", {})]
        return [("base", {})] + [(name, {name: v}) for name, values in
                                 self.sensitivity.gains.items() for v in values]

    def base_params(self) -> Params:
        """The sweep's parameters before any axis: the defaults with ``[params]`` applied
        (built once per distinct ``[params]``; a frozen pytree, shared by every caller)."""
        return _params_with(json.dumps(self.params, sort_keys=True), stepping.generation())

    def as_dict(self) -> dict:
        return self.model_dump(mode="json")

    def hash(self) -> str:
        """Hash of everything that determines the results (not the output folder)."""
        d = self.as_dict()
        # execution details that do not change the results' labels
        ignored = ("output", "chunk_size", "engine", "table", "memory_check")
        d["sweep"] = {k: v for k, v in d["sweep"].items() if k not in ignored}
        if not d["sweep"]["push_estimate"]:  # added later: off, the hash earlier results have
            del d["sweep"]["push_estimate"]
        d.pop("plot")
        blob = json.dumps(d, sort_keys=True).encode()
        return hashlib.sha256(blob).hexdigest()[:16]


@functools.lru_cache(maxsize=64)
def _params_with(overrides: str, registry: int) -> Params:
    """Params() with the JSON object ``overrides`` (dotted name -> value) applied; ``registry``:
    the method registry's :func:`~lipmjax.core.stepping.generation` (``Params()`` holds a gain
    section per registered method)."""
    params = Params()
    for key, value in json.loads(overrides).items():
        params = set_by_name(params, key, value)
    return params


def _flat(d: dict, prefix: str = "") -> dict[str, Any]:
    """``{"a": {"b": 1}}`` -> ``{"a.b": 1}`` (dotted keys stay as they are)."""
    out: dict[str, Any] = {}
    for key, value in d.items():
        if isinstance(value, dict):
            out.update(_flat(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def _check_backend_params(cfg: SweepConfig) -> None:
    """A leaf of a parameter section the sweep's backend does not model (``Backend.ignores``)
    may not be set, swept or varied: it would change nothing, silently."""
    spec = backends.get(cfg.sweep.backend)
    if not spec.ignores:
        return
    used = {f"params.{k}": v for k, v in _flat(cfg.params).items()}
    used.update({f"axes.{a}": cfg.axis_values(a) for a in cfg.param_axes()
                 if a in cfg.axes})
    used.update({f"sensitivity.gains.{g}": v for g, v in cfg.sensitivity.gains.items()})
    for where, value in used.items():
        leaf = where.split(".", 1)[1].removeprefix("gains.")
        if leaf.split(".")[0] in spec.ignores:
            raise ValueError(f"{where} = {value!r}: backend '{cfg.sweep.backend}' does not model "
                             f"the '{leaf.split('.')[0]}' section (its own physics has what those "
                             f"terms approximate); remove it, or run sweep.backend = 'point_mass'")


def _check_axes(cfg: SweepConfig) -> None:
    names = set(cfg.axes)
    known = set(axes_table.names()) | {n for n in leaf_names() if not n.startswith("push.")}
    for name in names:
        if name not in known:
            raise ValueError(_unknown("axes", name, sorted(known)))
    for name in names:
        if not cfg.axis_values(name):
            raise ValueError(f"axes.{name} = []: must hold at least one value")

    def push_values(name):
        values = cfg.axis_values(name)
        if isinstance(cfg.axes[name], Range):  # finite floats: only the first out of bounds
            bad = axes_table.AXES[name].first_out_of_bounds(np.asarray(values))
            values = [values[0]] if bad is None else [values[bad]]
        return values

    push = [n for n in cfg.axes if n in axes_table.AXES]
    axes_table.check_push_axes("axes", {n: push_values(n) for n in push}, cfg.sweep.horizon,
                               "sweep.horizon")
    for name in names - set(push):
        values = cfg.axis_values(name)
        meta = field_meta(name)
        if field_shape(name) != ():
            raise ValueError(f"axes.{name}: parameter '{name}' holds "
                             f"{field_shape(name)[0]} numbers (a vector); an axis takes one "
                             "number per value, so it cannot be an axis (set it in [params])")
        if meta["kind"] != "real":
            for v in values:  # names of a choice, true / false of a flag: checked by validate
                if isinstance(v, float) or (meta["kind"] == "flag" and not isinstance(v, bool)):
                    raise ValueError(f"axes.{name} value {v!r}: must be {describe(meta)}")
            if len(set(map(str, values))) != len(values):
                raise ValueError(f"axes.{name} = {values}: lists a value twice")
            continue
        for v in values:
            if isinstance(v, str) or not math.isfinite(v):
                raise ValueError(f"axes.{name} value {v!r}: must be a finite number")
    for name in names:
        _check_distinct(f"axes.{name}", name, cfg.axis_values(name))
    # rules between axes and the horizon
    if "onset" in names:  # the axes form a product: the latest onset meets the longest push
        onset, duration = max(cfg.axis_values("onset")), max(cfg.axis_values("duration"))
        if onset + duration > cfg.sweep.horizon + PUSH_FIT_TOL:
            raise ValueError(f"axes.onset value {onset:g} + axes.duration value {duration:g} = "
                             f"{onset + duration:g} s: every push must end within sweep.horizon "
                             f"= {cfg.sweep.horizon:g} s (raise the horizon or drop the late "
                             "onsets / long durations)")
    if "onset_phase" in names and cfg.sweep.settle + 1.5 >= cfg.sweep.horizon:
        raise ValueError(f"sweep.horizon = {cfg.sweep.horizon:g}: must exceed sweep.settle + 1.5 s "
                         "when onsets are given as phases")
    for name, values in cfg.sensitivity.gains.items():
        if name not in leaf_names() or name.startswith("push.") or field_meta(name)["kind"] != "real":
            raise ValueError(_unknown("sensitivity.gains", name, sorted(
                n for n in leaf_names() if not n.startswith("push.")
                and field_meta(n)["kind"] == "real")))
        if field_shape(name) != ():
            raise ValueError(f"sensitivity.gains.{name}: parameter '{name}' holds "
                             f"{field_shape(name)[0]} numbers (a vector); a gain scan takes one "
                             "number per value")
        if name in names:
            raise ValueError(f"sensitivity.gains.{name}: is also an axis; give it in one place")
        if not values:
            raise ValueError(f"sensitivity.gains.{name} = []: must hold at least one value")
        for v in values:
            if not math.isfinite(v):
                raise ValueError(f"sensitivity.gains.{name} value {v!r}: must be finite")
        _check_distinct(f"sensitivity.gains.{name}", name, values)
    columns = names | set(cfg.sensitivity.gains) | ({"varied"} if cfg.sensitivity.gains else set())
    for i, m in enumerate(cfg.plot.maps):
        for axis in (m.x, m.y, *m.where):
            if axis not in columns and axis not in axes_table.of_role(axes_table.STRENGTH):
                raise ValueError(_unknown("plot.maps axis", axis, sorted(columns)))
        if m.x == m.y:
            raise ValueError(f"plot.maps[{i}]: x = y = '{m.x}'; a map needs two different axes")
        for axis in (m.x, m.y):
            if axis in m.where:
                raise ValueError(f"plot.maps[{i}]: '{axis}' is both an axis of the map and in "
                                 "its where (a slice fixes an axis the map does not draw)")
            grid = slice_values(cfg, axis)
            bad = [v for v in grid if isinstance(v, str)]
            if bad or (axis in leaf_names() and field_meta(axis)["kind"] == "choice"):
                shown = ", ".join(repr(v) for v in (bad or cfg.axis_values(axis)))
                raise ValueError(f"plot.maps[{i}].{'x' if axis == m.x else 'y'} = '{axis}': a map "
                                 f"axis must take numbers, and '{axis}' takes {shown}; slice it "
                                 f"with where = {{ {axis} = ... }} instead")
        for key, want in m.where.items():
            grid = slice_values(cfg, key)
            if on_grid(want, grid) is None:
                shown = ", ".join(f"{v:g}" if isinstance(v, float) else repr(v) for v in grid)
                raise ValueError(f"plot.maps[{i}].where.{key} = {want!r}: not a value of the grid; "
                                 f"{key} takes {shown}")


def _check_distinct(where: str, name: str, values: list) -> None:
    """Refuse an axis that lists a value twice, or two equivalent values: numbers within
    :data:`SLICE_RTOL` relative (no table slice could tell them apart), directions that are the
    same angle (90 and 450 deg), a choice by two spellings ("icp" and "ICP"). Each would
    weight the no-fall fractions of the summary and the maps silently."""
    def shown(v):
        return f"{v:g}" if isinstance(v, float) else repr(v)

    choice = name in leaf_names() and field_meta(name)["kind"] == "choice"
    if choice:
        keys = [int(encode(name, v)) if isinstance(v, str) else v for v in values]
    elif name == "direction":
        keys = [v if isinstance(v, str) else float(v) % 360.0 for v in values]
    else:
        keys = list(values)
    is_number = [isinstance(k, (int, float)) and not isinstance(k, bool) for k in keys]
    numbers = [(k, i) for i, (k, num) in enumerate(zip(keys, is_number)) if num]
    others = [(str(k), i) for i, (k, num) in enumerate(zip(keys, is_number)) if not num]
    seen: dict = {}
    for k, i in others:
        if k in seen:
            raise ValueError(f"{where} = {_list_text(values)}: lists {shown(values[seen[k]])} "
                             "twice; each value must appear once (a repeated value weights the "
                             "no-fall fractions)")
        seen[k] = i
    if len(numbers) > 1:
        arr = np.asarray([k for k, _ in numbers], np.float64)
        order = np.argsort(arr, kind="stable")
        a = arr[order]
        close = np.abs(np.diff(a)) <= np.maximum(SLICE_RTOL * np.maximum(np.abs(a[1:]),
                                                                          np.abs(a[:-1])),
                                                 SLICE_RTOL * 1e-3)
        if close.any():
            j = int(np.argmax(close))
            first, second = (values[numbers[order[j]][1]], values[numbers[order[j + 1]][1]])
            same = (" (mod 360 deg)" if name == "direction" else " (one choice)" if choice
                    else f" within {SLICE_RTOL:g} relative")
            a_text, b_text = shown(first), shown(second)
            if a_text == b_text and first != second:
                a_text, b_text = repr(first), repr(second)
            what = "twice" if first == second else f"and {b_text}, the same value{same}"
            raise ValueError(f"{where} = {_list_text(values)}: lists {a_text} {what}; each "
                             "value must appear once (a repeated value weights the no-fall "
                             "fractions)")


def _list_text(values: list) -> str:
    if len(values) > 8:
        return f"[{len(values)} values]"
    return "[" + ", ".join(f"{v:g}" if isinstance(v, float) else repr(v) for v in values) + "]"




def slice_values(cfg: SweepConfig, key: str) -> list:
    """The distinct values the result column ``key`` takes in ``cfg``'s sweep (what a plot
    slice ``where = {key = ...}`` may name), sorted: an axis' values, a derived strength
    (magnitude = impulse / duration, or the reverse), ``varied``'s settings or a gain's values
    (with its base value)."""
    if key in cfg.axes:
        values = cfg.axis_values(key)
    elif key == "varied":
        values = [name for name, _ in cfg.settings()]
    elif key in cfg.sensitivity.gains:

        base = float(dict(iter_leaves(cfg.base_params()))[key])
        values = [base, *cfg.sensitivity.gains[key]]
    elif key in axes_table.of_role(axes_table.STRENGTH):  # the strength the sweep derives
        other = axes_table.axis_for(axes_table.STRENGTH, cfg.axes)
        durations = cfg.axis_values("duration")
        values = [v / d if key == "magnitude" else v * d for v in cfg.axis_values(other)
                  for d in durations if key != "magnitude" or d > 0]
    else:
        return []
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
        return sorted(set(float(v) for v in values))
    return sorted(set(values), key=str)


def on_grid(want, grid: list):
    """The value of ``grid`` that ``want`` names (numbers within :data:`SLICE_RTOL`
    relative, else equal as text), or None."""
    for v in grid:
        if isinstance(v, float) and isinstance(want, (int, float)) and not isinstance(want, bool):
            if math.isclose(v, float(want), rel_tol=SLICE_RTOL, abs_tol=SLICE_RTOL * 1e-3):
                return v
        elif str(v).lower() == str(want).lower():
            return v
    return None


def _unknown(where: str, name: str, known: list[str]) -> str:
    close = difflib.get_close_matches(name, known, n=1)
    hint = f" (did you mean '{close[0]}'?)" if close else ""
    return f"{where}: unknown name '{name}'{hint}; allowed: {', '.join(known)}"


def format_validation(err: ValidationError, root: type[BaseModel] | None = None) -> str:
    """pydantic's errors of a config (``root``: its model, default :class:`SweepConfig`) as
    one line: unknown keys with the allowed ones (and a did-you-mean), missing keys, and each
    bad value with what is allowed."""
    lines = []
    for e in err.errors():
        loc = ".".join(str(p) for p in e["loc"])
        kind = e["type"]
        if kind == "extra_forbidden":
            parent, key = e["loc"][:-1], str(e["loc"][-1])
            model = _model_at(parent, root or SweepConfig)
            fields = sorted(model.model_fields) if model else []
            lines.append(_unknown(".".join(map(str, parent)) or "config", key, fields))
        elif kind == "missing":
            lines.append(f"{loc}: missing (required)")
        else:
            value = e.get("input")
            msg = e["msg"].removeprefix("Value error, ")
            # a whole-config or whole-section check names its keys itself: no dump of the table
            if not loc:
                lines.append(msg)
            elif isinstance(value, dict) and kind == "value_error":
                lines.append(f"{loc}: {msg}")
            else:
                lines.append(f"{loc} = {value!r}: {msg}")
    return "; ".join(dict.fromkeys(lines))


def _model_at(loc, root: type[BaseModel]) -> type[BaseModel] | None:
    model: Any = root
    for part in loc:
        field = model.model_fields.get(str(part)) if hasattr(model, "model_fields") else None
        if field is None:
            return None
        model = field.annotation
    return model if isinstance(model, type) and issubclass(model, BaseModel) else None


# tables whose keys are dotted parameter names: ``--set params.proposed.k_p=80`` sets the key
# "proposed.k_p" of [params] (and of a tuning config's [gains], ``--set gains.proposed.k_p=[..]``)
TABLE_KEYS = ("params", "axes", "gains")


def apply_override(raw: dict, key: str, value: Any) -> None:
    """``--set sweep.horizon=4``, ``--set params.proposed.k_p=80``, ``--set axes.duration=[0.1]``,
    ``--set gains.proposed.k_p=[40,200]`` (tuning configs)."""
    head, _, rest = key.partition(".")
    if head in TABLE_KEYS and rest:
        table = raw.setdefault(head, {})
        if not isinstance(table, dict):
            raise ConfigError(f"--set {key}: '{head}' is not a table")
        table[rest] = value
        return
    parts = key.split(".")
    node = raw
    for part in parts[:-1]:
        node = node.setdefault(part, {})
        if not isinstance(node, dict):
            raise ConfigError(f"--set {key}: '{part}' is not a table")
    node[parts[-1]] = value


def parse_config(raw: dict, source: str = "<config>",
                 origins: dict[str, str] | None = None) -> SweepConfig:
    """Validate a sweep config (a TOML's dict, overrides applied); raises :class:`ConfigError`
    naming ``source`` (the file) or, for a key in ``origins`` (``params.KEY`` / ``axes.NAME``
    -> e.g. "--set params.robot.z0=1000" or "--params tuned.toml"), where that value came from."""
    if "tune" in raw and "sweep" not in raw:
        raise ConfigError(f"{source}: a tuning config (it has a [tune] table, no [sweep]): run "
                          f"`lipmjax tune {source} --out DIR`")
    raw = copy.deepcopy(raw)
    try:
        cfg = SweepConfig.model_validate(raw)
    except ValidationError as err:
        msg = format_validation(err)
        raise ConfigError(f"{_origin_of(msg, origins or {}, source)}: {msg}") from None
    origins = origins or {}
    check_params(cfg.params, cfg.sweep.horizon, "sweep.horizon", source, origins)
    where = "[params]"
    try:
        for name in cfg.param_axes():
            gain = name in cfg.sensitivity.gains
            where = (f"{source}: [sensitivity.gains] {name}" if gain
                     else origins.get(f"axes.{name}", f"{source}: [axes] {name}"))
            for v in (cfg.sensitivity.gains[name] if gain else cfg.axis_values(name)):
                params = validate(set_by_name(cfg.base_params(), name, v))
                check_model(params, cfg.sweep.horizon, "sweep.horizon")
    except ParameterError as err:
        raise ConfigError(f"{where}: {err}") from None
    return cfg


def _origin_of(msg: str, origins: dict[str, str], source: str) -> str:
    """Where the values an error message names came from: the ``--set`` / ``--params`` of
    each key of ``origins`` the message names (``axes.magnitude = ...``), else ``source``."""
    import re

    named = [o for k, o in origins.items() if re.search(rf"(^|[ ;]){re.escape(k)}( =| value|:|\.|$)", msg)]
    return "; ".join(dict.fromkeys(named)) or source


def check_params(table: dict[str, Any], horizon: float, horizon_name: str, source: str,
                 origins: dict[str, str]) -> Params:
    """The defaults with a ``[params]`` table applied, each key checked in turn (name, shape,
    dtype, range: :func:`lipmjax.core.params.validate`) and then the whole model
    (:func:`lipmjax.core.params.check_model`); a :class:`ConfigError` names where the bad value
    came from (``origins``: ``params.KEY`` -> "--set params.KEY=...", "--params FILE"; else
    ``source``'s [params])."""
    def origin(key: str) -> str:
        return origins.get(f"params.{key}", f"{source}: [params]")

    params = Params()
    for key, value in table.items():
        try:
            params = set_by_name(params, key, value)
            check_value(key, getattr_path(params, key))
        except ParameterError as err:
            raise ConfigError(f"{origin(key)}: {err}") from None
        except (TypeError, ValueError) as err:  # a value numpy cannot hold (a table)
            raise ConfigError(f"{origin(key)}: parameter '{key}' = {value!r}: {err}") from None
    try:
        check_model(validate(params), horizon, horizon_name)
    except ParameterError as err:
        named = [origin(k) for k in table if any(f"{k}{end}" in str(err)
                                                 for end in ("'", " =", "["))]
        raise ConfigError(f"{'; '.join(dict.fromkeys(named)) or source}: {err}") from None
    return params


def read_params_file(path: str | Path) -> dict[str, Any]:
    """The ``[params]`` table of a TOML file (e.g. ``lipmjax tune``'s ``tuned.toml``)."""
    path = Path(path)
    raw = load_toml(path, "--params file")
    if not isinstance(raw.get("params"), dict):
        raise ConfigError(f"--params {path}: has no [params] table")
    return raw["params"]


def load_config(path: str | Path, overrides: dict[str, Any] | None = None,
                params_file: str | Path | None = None,
                notes: list[str] | None = None) -> SweepConfig:
    """Read, override and validate a TOML sweep config; raises :class:`ConfigError`.
    ``params_file``: a TOML whose ``[params]`` is merged into the config's own (a key in both
    is an error). ``notes``: a list that receives one line per value that ``overrides``
    takes over from ``params_file`` (which source beats which), for the CLI to print."""
    path = Path(path)
    raw = load_toml(path)
    origins: dict[str, str] = {}
    if params_file is not None:
        own = raw.setdefault("params", {})
        if not isinstance(own, dict):
            raise ConfigError(f"{path}: params = {own!r}: must be a table")
        for key, value in read_params_file(params_file).items():
            if key in own:
                raise ConfigError(f"--params {params_file}: '{key}' is also in {path}'s [params] "
                                  "(give it in one place)")
            own[key] = value
            origins[f"params.{key}"] = f"--params {params_file}"
    override_all(raw, overrides or {}, str(path), notes, origins)
    return parse_config(raw, str(path), origins)


def override_all(raw: dict, overrides: dict[str, Any], source: str, notes: list[str] | None,
                 origins: dict[str, str]) -> dict[str, str]:
    """Apply ``--set`` ``overrides`` to the raw config read from ``source``; ``origins`` (key ->
    where its value came from) gains "--set KEY=VALUE" per key, and ``notes`` a line per value
    an override replaces that came from another input than the config file (``--params``, an
    earlier ``--set``), naming it. Returns ``origins``."""
    for key, value in overrides.items():
        before = _lookup(raw, key)
        # overriding the config file is what --set is for; overriding another input is said
        if before is not _MISSING and notes is not None and key in origins:
            was = origins[key]
            notes.append(f"{set_text(key, value)} overrides {key} = "
                         f"{json.dumps(before)} from {was}")
        apply_override(raw, key, value)
        origins[key] = set_text(key, value)
    return origins


_MISSING = object()


def _lookup(raw: dict, key: str) -> Any:
    """The value at an override's ``key`` in a raw config (as :func:`apply_override` reads
    it), or ``_MISSING``."""
    head, _, rest = key.partition(".")
    if head in TABLE_KEYS and rest:
        table = raw.get(head)
        return table.get(rest, _MISSING) if isinstance(table, dict) else _MISSING
    node: Any = raw
    for part in key.split("."):
        if not isinstance(node, dict) or part not in node:
            return _MISSING
        node = node[part]
    return node


def load_toml(path: str | Path, what: str = "config file") -> dict:
    """The TOML file ``path`` as a dict; a :class:`ConfigError` naming the file (and the line
    and column of a decoding or syntax error) when it is missing, a folder, unreadable, not
    UTF-8 or not TOML."""
    path = Path(path)
    if path.is_dir():
        raise ConfigError(f"{what} '{path}' is a folder; give a TOML file (see sweeps/)")
    if not path.is_file():
        raise ConfigError(f"{what} '{path}' does not exist")
    try:
        data = path.read_bytes()
    except OSError as err:
        raise ConfigError(f"{what} '{path}' cannot be read: {err.strerror}") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as err:
        line = data.count(b"\n", 0, err.start) + 1
        column = err.start - (data.rfind(b"\n", 0, err.start) + 1) + 1
        raise ConfigError(f"{path}: not UTF-8 text: byte 0x{data[err.start]:02x} at line {line}, "
                          f"column {column} (TOML files are UTF-8; save it as UTF-8)") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{path}: not valid TOML: {err}") from None
