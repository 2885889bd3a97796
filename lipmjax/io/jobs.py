"""Figure jobs: what a report asks to be drawn, as data.

The sweep layer decides which figures a report has and computes their data; it never imports
matplotlib or the drawing layer. It hands a list of :class:`Figure` jobs to a :data:`Drawer`
that its caller passes in (the command line passes :func:`lipmjax.viz.figure_pool.draw`, which
draws them in worker processes), so the arrows between ``sweep`` and ``viz`` stay absent in
both directions.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path
from typing import TypeAlias


@dataclasses.dataclass(frozen=True)
class Figure:
    """One figure of a report: ``lipmjax.viz.plotting.<plot>(*args, **kwargs)`` saved as
    ``<stem>.<ext>`` for each format. Its arguments are small (a map receives each method's
    no-fall grid as arrays, never the rows), so it is cheap to send to a drawing process."""

    plot: str
    args: tuple
    kwargs: dict
    stem: str


# draw(jobs, out folder, formats) -> the file names written, in the jobs' order
Drawer: TypeAlias = Callable[[list[Figure], Path, list[str]], list[str]]
