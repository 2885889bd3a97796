"""Every column lipmjax writes, with its unit and meaning: the one table.

Result tables (``results.parquet``, ``summary.csv``, ``boundary.parquet``, ``gap.parquet``)
and the JSON of ``lipmjax rollout --json`` / ``lipmjax replay --json`` (its ``units`` key) name
their columns from here; ``docs/columns.md`` is written from it (:func:`markdown`, checked by
tests/test_cli.py), and a test checks that every column of a sweep's tables has an entry.
A swept parameter's column is its dotted name (``proposed.k_p``); its unit and meaning come
from its field in :mod:`lipmjax.core.params` (:func:`describe`). Pure Python: no JAX.
"""

from __future__ import annotations

import dataclasses

from lipmjax.core.params import ParameterError, field_meta
from lipmjax.core.params import describe as allowed
from lipmjax.scenarios import axes as push_axes


@dataclasses.dataclass(frozen=True)
class Column:
    """One column.

    Attributes:
      name: the column (and JSON key) name.
      unit: SI unit; "-" dimensionless, "bool", "name" (a string), "count", "index".
      meaning: what it holds, one sentence.
      tables: where it appears ("results", "summary", "boundary", "gap", "rollout").
    """

    name: str
    unit: str
    meaning: str
    tables: tuple[str, ...]


_R, _S, _B, _G, _O, _C, _L = ("results", "summary", "boundary", "gap", "rollout", "cells",
                              "limits")

def _push_columns() -> tuple[Column, ...]:
    """The registered push axes' columns, from their rows (:mod:`lipmjax.scenarios.axes`):
    the one place that says an axis's unit and meaning."""
    return tuple(Column(a.name, a.unit, a.meaning, a.tables) for a in push_axes.AXES.values())


COLUMNS: dict[str, Column] = {c.name: c for c in (
    # identity and the push
    Column("method", "name", "stepping method (lipmjax.methods)", (_R, _S, _B, _G, _O)),
    Column("backend", "name", "simulation backend: point_mass or mjx (rigid body)", (_R,)),
    Column("scenario", "index", "scenario number in the sweep's grid (the axes' product, "
           "before replicas); with the method and replica it identifies a row", (_R, _B, _G)),
    Column("replica", "index", "replica of the scenario: 0 nominal, > 0 with the seeded "
           "jitter ([jitter], sweep.seed)", (_R, _B, _G)),
    *_push_columns(),
    Column("varied", "name", "sensitivity sweeps: the gain varied in this row, 'base' for the "
           "base setting", (_R,)),
    Column("onset_applied", "s", "push onset as simulated: onset plus the replica's jitter",
           (_R, _B)),
    Column("horizon", "s", "simulated time of the rollout (whole control periods)", (_O,)),
    # the outcome (docs/falls.md)
    Column("fell", "bool", "a fall criterion fired within the horizon (docs/falls.md)",
           (_R, _O)),
    Column("fall_time", "s", "time of the fall; NaN in tables (null in JSON) without a fall",
           (_R, _O)),
    Column("criterion", "name", "the fall criterion that fired first ('none' without a fall; "
           "docs/falls.md)", (_R, _O)),
    Column("steps", "count", "swing-foot touchdowns after a lift above falls.step_lift or at "
           "least falls.step_shift from where the sole lifted", (_R, _O)),
    Column("zmp_sat_time", "s", "time the desired ZMP lay outside the support region (saturated, "
           "eq. 5)", (_R, _O)),
    Column("peak_icp_out", "m", "largest distance of the ICP outside the support region",
           (_R, _O)),
    Column("peak_width", "m", "widest lateral stance (distance between the sole centres) in "
           "double support", (_R, _O)),
    Column("regained", "bool / count", "back on the stepping cycle at the end of the horizon "
           "(docs/falls.md); in cells: how many of the cell's scenarios are", (_R, _O, _C)),
    Column("impulse_delivered", "N s", "impulse applied within the horizon, summed over the "
           "ticks (equals impulse for a push that fits in the horizon, up to float rounding)",
           (_R,)),
    # summary.csv
    Column("scope", "name", "summary row kind: 'overall' (per method) or 'cell' (per duration "
           "and onset)", (_S,)),
    Column("no_fall_fraction", "-", "fraction of the rows without a fall", (_S, _C)),
    Column("largest_recovered_impulse", "N s", "largest impulse recovered (no fall)", (_S, _C)),
    Column("smallest_fallen_impulse", "N s", "smallest impulse that fell (below "
           "largest_recovered_impulse: a non-monotonic boundary)", (_S, _C)),
    Column("recovered_clipped", "bool", "largest_recovered_impulse is the largest impulse of "
           "the grid (of the method, or of the cell's line): the true limit lies beyond the "
           "grid, extend the magnitude axis", (_S,)),
    # cells.parquet ([sweep] table = "cells"): per map cell, over its replicas
    Column("n", "count", "scenarios in the cell (its replicas)", (_C,)),
    Column("no_fall", "count", "scenarios without a fall", (_C,)),
    # the fall criteria of lipmjax.core.outcome.Criterion (a test checks this list against it)
    *(Column(f"fell_{c}", "count", f"scenarios that fell by {c.upper()} (docs/falls.md)", (_C,))
      for c in ("com_reach", "foot_overlap", "torso_low", "tilt", "body_contact", "diverged",
                "leg_collision")),
    *(Column(f"mean_{k}", unit, f"mean of {k} over the cell" + extra, (_C,))
      for k, unit, extra in (("fall_time", "s", "'s fallen scenarios (NaN if none)"),
                             ("steps", "count", ""), ("zmp_sat_time", "s", ""),
                             ("peak_icp_out", "m", ""), ("peak_width", "m", ""),
                             ("impulse_delivered", "N s", ""))),
    Column("largest_recovered_magnitude", "N", "the cell's magnitude if any of its scenarios "
           "was recovered, else NaN", (_C,)),
    Column("smallest_fallen_magnitude", "N", "the cell's magnitude if any of its scenarios "
           "fell, else NaN", (_C,)),
    # the ideal-controller limit (lipmjax.core.limit, docs/paper.md "Limits no controller can beat")
    Column("limit_impulse", "N s", "the cell's ideal-controller limit: the largest impulse after "
           "which some stepping sequence of up to 7 steps still captures the LIPM under the "
           "plant's own bounds, from the method's gait at the onset (in summary: the largest "
           "over the cell's parameter settings; overall: over the cells)", (_S, _C, _L)),
    Column("limit_impulse_1step", "N s", "the same limit with at most one step", (_C, _L)),
    Column("limit_steps", "count", "steps of the schedule that attains limit_impulse",
           (_C, _L)),
    Column("limit_share", "-", "impulse / limit_impulse (cells); largest recovered impulse / "
           "limit_impulse (summary cells; overall: the largest over the cells); NaN where "
           "undefined (no push recovered, or a zero limit)", (_S, _C)),
    Column("mean_limit_share", "-", "summary, overall: the mean of the cells' limit_share "
           "(cells without a recovered push left out)", (_S,)),
    # boundary.parquet
    Column("jitter_com_x", "m", "replica jitter of the initial COM, x", (_B,)),
    Column("jitter_com_y", "m", "replica jitter of the initial COM, y", (_B,)),
    Column("jitter_onset", "s", "replica jitter of the onset", (_B,)),
    Column("magnitude_lo", "N", "bisection: largest magnitude known to be recovered", (_B,)),
    Column("magnitude_hi", "N", "bisection: smallest magnitude known to fall (inf if "
           "boundary.magnitude_max was recovered)", (_B,)),
    Column("magnitude_boundary", "N", "bisection's estimate of the largest recoverable "
           "magnitude", (_B,)),
    Column("bracket", "N", "magnitude_hi - magnitude_lo (NaN if not bracketed)", (_B,)),
    Column("fell_at_zero", "bool", "the unpushed scenario fell", (_B,)),
    Column("recovered_at_max", "bool", "boundary.magnitude_max was recovered (the boundary is "
           "above the searched range)", (_B,)),
    Column("impulse_boundary", "N s", "magnitude_boundary * duration", (_B,)),
    # gap.parquet
    Column("fell_point_mass", "bool", "the point-mass sweep's label", (_G,)),
    Column("fell_rigid", "bool", "the rigid-body (MJX) sweep's label", (_G,)),
    Column("criterion_rigid", "name", "the rigid-body sweep's fall criterion", (_G,)),
    Column("agree", "bool", "fell_point_mass == fell_rigid", (_G,)),
    Column("category", "index", "0 both fall, 1 only the rigid body recovers, 2 only the point "
           "mass recovers, 3 both recover", (_G,)),
)}


def describe(name: str) -> Column:
    """The :class:`Column` of ``name``: from :data:`COLUMNS`, or a swept parameter's (its
    dotted name) from its field in :mod:`lipmjax.core.params`. KeyError for anything else."""
    if name in push_axes.AXES:  # the live registry: an axis registered after import too
        a = push_axes.AXES[name]
        return Column(a.name, a.unit, a.meaning, a.tables)
    if name in COLUMNS:
        return COLUMNS[name]

    try:
        meta = field_meta(name)
    except ParameterError:
        raise KeyError(f"column '{name}' is not documented in lipmjax/io/columns.py") from None
    return Column(name, meta["unit"], f"swept parameter {name} (lipmjax/core/params.py; "
                  f"{allowed(meta)})", (_R,))


def unit(name: str) -> str:
    """The unit of column ``name`` (:func:`describe`)."""
    return describe(name).unit


def units_of(record: dict) -> dict[str, str]:
    """{key: unit} for the keys of a JSON record that are columns (others are skipped)."""
    out = {}
    for key in record:
        try:
            out[key] = unit(key)
        except KeyError:
            continue
    return out


def markdown() -> str:
    """docs/columns.md: the table of every column."""
    lines = [
        "# Columns and units",
        "",
        "Every column lipmjax writes, from `lipmjax/io/columns.py` (this file is generated from it:",
        "`python -c \"from lipmjax.io.columns import markdown; print(markdown())\" > docs/columns.md`;",
        "tests/test_cli.py checks that it is current). SI units; `-` dimensionless. A swept",
        "parameter's column is its dotted name (`proposed.k_p`), in the unit of its field in",
        "`lipmjax/core/params.py`. `lipmjax rollout --json` and `lipmjax replay --json` carry the units",
        "of their keys under `units`.",
        "",
        "| column | unit | meaning | in |",
        "|---|---|---|---|",
    ]
    for c in COLUMNS.values():
        lines.append(f"| `{c.name}` | {c.unit} | {c.meaning} | {', '.join(c.tables)} |")
    lines += ["", "Tables: results = `results.parquet`, summary = `summary.csv`, boundary = "
              "`boundary.parquet`, gap = `gap.parquet`, cells = `cells.parquet`, limits = `limits.parquet` (one row per "
              "distinct method, setting, duration, onset and direction), rollout = `lipmjax "
              "rollout --json` (and `replay --json`)."]
    return "\n".join(lines) + "\n"
