"""Tuning configs: TOML files validated with pydantic before any work starts, as sweep configs
are (lipmjax/scenarios/config.py): every error names the key, the value and what is allowed.

See ``sweeps/tune_*.toml`` and docs/tune.md for the format.
"""

from __future__ import annotations

import copy
import math
from pathlib import Path
from typing import Any, Literal, get_args

from pydantic import Field, ValidationError, field_validator, model_validator

from lipmjax.core import stepping
from lipmjax.core.params import (
    LandingTarget,
    ParameterError,
    check_model,
    describe,
    field_meta,
    iter_fields,
    set_by_name,
    validate,
)
from lipmjax.methods import get, names
from lipmjax.scenarios import axes as axes_table
from lipmjax.scenarios.config import (
    AxisValues,
    ConfigError,
    Range,
    _check_distinct,
    _origin_of,
    _params_with,
    _Strict,
    _unknown,
    check_params,
    format_validation,
    load_toml,
    override_all,
)

Optimizer = Literal["gradient", "cmaes", "random"]
OPTIMIZERS = get_args(Optimizer)
Landing = Literal["icp", "regulator_zmp"]  # the members of LandingTarget, lower case
LANDINGS = get_args(Landing)
if LANDINGS != tuple(t.name.lower() for t in LandingTarget):
    raise ImportError(f"tune landings {LANDINGS} != LandingTarget's members")
# a gain whose bounds span this ratio or more (both > 0) is searched on a log scale
LOG_RATIO = 10.0


class TuneSection(_Strict):
    name: str = Field(min_length=1)
    methods: list[str] = Field(min_length=1, description="stepping methods to tune, each alone")
    landing: Landing = Field("icp", description="landing.target of every rollout")
    optimizer: Optimizer = "gradient"
    budget: int = Field(ge=1, le=10**9, description="training rollouts per method (one push "
                        "under one candidate's gains, forward or forward+backward)")
    seed: int = Field(0, ge=0)
    horizon: float = Field(4.0, gt=0.0, le=60.0, description="[s] simulated time per push")
    settle: float = Field(2.0, ge=0.0, description="[s] reference time for onset_phase")
    batch: int = Field(0, ge=0, description="training pushes per evaluation; 0 = all")
    learning_rate: float = Field(0.05, gt=0.0, le=1.0, description="gradient: Adam step in "
                                 "the unit box of the bounds")
    popsize: int = Field(0, ge=0, le=1000, description="cmaes / random: candidates per "
                         "generation; 0 = CMA-ES's default 4 + 3 ln(dim)")
    sigma0: float = Field(0.25, gt=0.0, le=1.0, description="cmaes: initial step in the unit box")

    @field_validator("methods")
    @classmethod
    def _methods(cls, v):

        for name in v:
            if name not in names():
                raise ValueError(_unknown("tune.methods", name, list(names())))
        if len(set(v)) != len(v):
            raise ValueError(f"methods {v} lists a method twice")
        return v


class PushSet(_Strict):
    """A push set: the product of its axes, lateral toward the swing foot. Its keys are push
    axes of :mod:`lipmjax.scenarios.axes` (any registered one but the direction: the pushes
    are lateral), read by the same rows as a sweep's ``[axes]``."""

    values: dict[str, AxisValues]

    @model_validator(mode="before")
    @classmethod
    def _names(cls, raw):
        if not isinstance(raw, dict):
            return raw
        allowed = [n for n in axes_table.names()
                   if axes_table.AXES[n].role != axes_table.DIRECTION]
        for name in raw:
            if name not in allowed:
                raise ValueError(f"unknown name {name!r}; allowed: {', '.join(sorted(allowed))}")
        return {"values": raw}

    def axes(self) -> dict[str, list]:
        return {name: spec.values() if isinstance(spec, Range) else list(spec)
                for name, spec in self.values.items()}


class TuneConfig(_Strict):
    tune: TuneSection
    gains: dict[str, list[float]] = Field(min_length=1)
    train: PushSet
    heldout: PushSet
    params: dict[str, Any] = {}

    @model_validator(mode="after")
    def _check(self):
        _check_gains(self)
        for where in ("train", "heldout"):
            _check_pushes(where, getattr(self, where).axes(), self.tune)
        _check_disjoint(self.train.axes(), self.heldout.axes())
        n_train = math.prod(len(v) for v in self.train.axes().values())
        per_eval = self.tune.batch if 0 < self.tune.batch < n_train else n_train
        if self.tune.budget < per_eval:
            raise ValueError(f"tune.budget = {self.tune.budget}: must allow one evaluation of "
                             f"the training pushes, >= {per_eval} rollouts")
        for method in self.tune.methods:
            n = len(method_gains(self, method))
            if n == 0:
                raise ValueError(f"tune.methods: '{method}' has no gain in [gains] that acts on "
                                 "it (its own section, or a shared parameter)")
            if self.tune.optimizer == "cmaes" and n < 2:
                raise ValueError(f"tune.optimizer = 'cmaes' with {n} gain for '{method}': "
                                 "CMA-ES needs at least 2 gains (use 'gradient' or 'random')")
        return self

    def base_params(self):
        """The defaults with ``[params]`` and ``tune.landing`` applied."""
        import json

        return set_by_name(_params_with(json.dumps(self.params, sort_keys=True), stepping.generation()),
                           "landing.target", self.tune.landing)

    def as_dict(self) -> dict:
        return self.model_dump(mode="json")


def method_gains(cfg: TuneConfig, method: str) -> dict[str, list[float]]:
    """The ``[gains]`` that act on ``method``: all but those of another method's own section
    (``previous.*`` does nothing to the proposed method), so one config may tune both."""

    own = get(method).params_section
    others = {get(n).params_section for n in names()} - {own, None}
    return {n: b for n, b in cfg.gains.items() if n.split(".")[0] not in others}


def gain_scale(low: float, high: float) -> str:
    """"log" for bounds spanning LOG_RATIO or more (both positive), else "linear"."""
    return "log" if low > 0.0 and high / low >= LOG_RATIO else "linear"


def _check_gains(cfg: TuneConfig) -> None:
    tunable = tunable_names()
    for name, bounds in cfg.gains.items():
        if name not in tunable:
            raise ValueError(_unknown("gains", name, tunable))
        if len(bounds) != 2:
            raise ValueError(f"gains.{name} = {bounds}: must be [low, high]")
        low, high = bounds
        if not (math.isfinite(low) and math.isfinite(high)) or not low < high:
            raise ValueError(f"gains.{name} = {bounds}: must be two finite numbers, low < high")
        meta = field_meta(name)
        for v in (low, high):
            try:
                validate(set_by_name(_params_with("{}", stepping.generation()), name, v))
            except ParameterError:
                raise ValueError(f"gains.{name} = {bounds}: bound {v:g} outside the "
                                 f"parameter's range ({describe(meta)})") from None
            try:
                check_model(set_by_name(_params_with("{}", stepping.generation()), name, v), cfg.tune.horizon,
                            "tune.horizon")
            except ParameterError as err:
                raise ValueError(f"gains.{name} = {bounds}: bound {v:g}: {err}") from None
        if name in cfg.params:
            raise ValueError(f"gains.{name}: is also set in [params]; give it in one place")
        if name == "landing.target":
            raise ValueError("gains.landing.target: the landing rule is tune.landing")


def tunable_names() -> list[str]:
    """The parameters ``[gains]`` may tune: every scalar real leaf but the push's and the
    initial state's."""
    import numpy as np

    return [n for n, value, meta in iter_fields(_params_with("{}", stepping.generation()))
            if meta["kind"] == "real" and np.ndim(value) == 0
            and not n.startswith(("push.", "initial."))]


def _check_pushes(where: str, axes: dict, tune: TuneSection) -> None:
    axes_table.check_push_axes(where, axes, tune.horizon, "tune.horizon")
    for name, values in axes.items():
        _check_distinct(f"{where}.{name}", name, values)
    if "onset_phase" in axes and tune.settle + 1.5 >= tune.horizon:
        raise ValueError(f"tune.horizon = {tune.horizon:g}: must exceed tune.settle + 1.5 s "
                         "when onsets are given as phases")


def _check_disjoint(train: dict, heldout: dict) -> None:
    """The held-out set must use other durations, onsets and strengths than the training set."""
    for role in (axes_table.STRENGTH, axes_table.DURATION, axes_table.TIMING):
        a = next(n for n in axes_table.of_role(role) if n in train)
        b = next(n for n in axes_table.of_role(role) if n in heldout)
        if a != b:
            continue  # different axes (e.g. impulse vs magnitude): no shared value to find
        shared = sorted({round(float(v), 9) for v in train[a]}
                        & {round(float(v), 9) for v in heldout[b]})
        if shared:
            raise ValueError(f"heldout.{b}: shares the value(s) {', '.join(f'{v:g}' for v in shared)} "
                             f"with train.{a}; the held-out pushes must be disjoint (other "
                             "durations, onsets and strengths)")


def parse_tune_config(raw: dict, source: str = "<config>",
                      origins: dict[str, str] | None = None) -> TuneConfig:
    if "sweep" in raw and "tune" not in raw:
        raise ConfigError(f"{source}: a sweep config (it has a [sweep] table, no [tune]): run "
                          f"`lipmjax sweep {source}`")
    raw = copy.deepcopy(raw)
    try:
        cfg = TuneConfig.model_validate(raw)
    except ValidationError as err:
        # a push set's axes are its own keys (PushSet.values holds them)
        msg = format_validation(err, TuneConfig).replace("train.values.", "train.").replace(
            "heldout.values.", "heldout.")
        raise ConfigError(f"{_origin_of(msg, origins or {}, source)}: {msg}") from None
    check_params(cfg.params, cfg.tune.horizon, "tune.horizon", source, origins or {})
    try:
        validate(cfg.base_params())
    except ParameterError as err:
        raise ConfigError(f"{source}: [params]: {err}") from None
    return cfg


def load_tune_config(path: str | Path, overrides: dict[str, Any] | None = None,
                     notes: list[str] | None = None) -> TuneConfig:
    """Read, override (``--set tune.optimizer=cmaes``, ``--set gains.proposed.k_p=[40,200]``)
    and validate a TOML tuning config; raises :class:`~lipmjax.scenarios.config.ConfigError`.
    ``notes`` receives a line per value an override replaces (as
    :func:`lipmjax.scenarios.config.load_config`)."""
    raw = load_toml(path)
    origins = override_all(raw, overrides or {}, str(path), notes, {})
    return parse_tune_config(raw, str(path), origins)
