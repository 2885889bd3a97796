"""Slices of a result or cells table at grid values (``[plot] maps`` ``where``), without
matplotlib or JAX (the report's host side and the figures share it)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import pandas as pd

# Relative tolerance of a slice's value against the grid's values (the config's check of
# [plot] maps, lipmjax.scenarios.config, and select): above the rounding of a {start, stop, num}
# range's values (a few 1e-16 relative), far below any grid spacing.
SLICE_RTOL = 1e-9


def select(df: pd.DataFrame, where: dict) -> pd.DataFrame:
    """Rows whose columns hold the values of ``where`` (numbers within :data:`SLICE_RTOL`
    relative). A value that no row holds raises ValueError listing the values it may take
    (never the nearest one under the requested title)."""
    keep = np.ones(len(df), bool)
    for key, want in where.items():
        col = df[key]
        if isinstance(want, str) or col.dtype == object or col.dtype == bool:
            hit = (col.astype(str).str.lower() == str(want).lower()).to_numpy()
        else:
            hit = np.isclose(col.to_numpy(float), float(want), rtol=SLICE_RTOL, atol=0.0)
        if not hit.any():
            values = ", ".join(str(v) for v in sorted(col.unique(), key=str))
            raise ValueError(f"slice {key} = {want!r}: no row holds it; {key} takes {values}")
        keep &= hit
    return df[keep]  # may be empty where the values exist but never together


def no_fall_grid(df: pd.DataFrame, x: str, y: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """No-fall fraction on the (x, y) grid, aggregated over every other axis and replica:
    from result rows (``fell``) or from a cells table (counts ``no_fall`` of ``n``)."""
    if "fell" not in df and {"no_fall", "n"} <= set(df.columns):
        g = df.groupby([y, x])[["no_fall", "n"]].sum()
        frac = (g["no_fall"] / g["n"]).unstack(x)
        return frac.columns.to_numpy(float), frac.index.to_numpy(float), frac.to_numpy(float)
    frac = (~df["fell"].astype(bool)).groupby([df[y], df[x]]).mean().unstack(x)
    return frac.columns.to_numpy(float), frac.index.to_numpy(float), frac.to_numpy(float)
