"""Drawing a sweep's figures beside the main process (no JAX).

Matplotlib draws one figure at a time on one core: on the default sweep its two maps, each
saved as PNG and PDF, took 5-6 s of a 15 s run on 2 cores, while the second core sat idle
(2.3-3.2 s with the workers, BENCHMARKS.md). So
``lipmjax sweep`` and ``lipmjax plot`` start a few drawing processes first thing
(:func:`start`): they import matplotlib while the main process imports JAX and runs the
scenarios, and the report (:func:`draw`) hands them the figures (the main process then never
imports matplotlib).

A figure is a :class:`lipmjax.io.jobs.Figure` job: the name of a :mod:`lipmjax.viz.plotting` function, its
arguments (small: a map receives each method's no-fall grid as arrays, never the rows) and
the files to save. Every file is the one the main process would draw (same code, same
matplotlib defaults): the PNGs are the same pixel for pixel with or without workers
(tests/test_sweep.py). A worker that
dies is replaced by drawing its figures in the main process; a figure that fails raises its
error in the main process as if drawn there.

How many workers: ``LIPMJAX_FIGURE_WORKERS`` (0: draw in the main process), else one per figure,
at most one per core and at most :data:`MAX_AUTO_WORKERS`. Callers in
a Python session (tests, notebooks) start none unless they call :func:`start`, so
``write_report`` alone draws in its own process.
"""

from __future__ import annotations

import os
from concurrent.futures import Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

from lipmjax.io.jobs import Figure

# more would each cost an import of matplotlib and about 130 MB of memory for no gain on a
# report of a few figures
MAX_AUTO_WORKERS = 4
DPI = 130

_pool: ProcessPoolExecutor | None = None
_workers = 0
# the figures handed to the workers since the pool started (stop() lets them finish)
_figures: list[Future] = []
# figure stem -> the process id that drew it, for the last draw() (tests, diagnostics)
DRAWN_BY: dict[str, int] = {}


def cores() -> int:
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def workers_for(n_figures: int) -> int:
    """Drawing processes worth starting for a report of ``n_figures`` figures. Raises
    :class:`lipmjax.runtime.envvars.EnvError` for a bad ``LIPMJAX_FIGURE_WORKERS``."""
    from lipmjax.runtime import envvars

    setting = envvars.read("LIPMJAX_FIGURE_WORKERS")
    if setting is not None:
        return min(setting, n_figures)
    return min(n_figures, cores(), MAX_AUTO_WORKERS)


def _warm_up() -> None:
    """A worker's first act: ignore Ctrl-C (the main process handles it and stops the pool),
    import matplotlib and draw a text once (its fonts load) while the sweep runs."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    from lipmjax.viz import plotting

    fig = plotting.plt.figure()
    fig.text(0.5, 0.5, "lipmjax")
    fig.canvas.draw()
    plotting.plt.close(fig)


def _ready() -> int:
    return os.getpid()


def start(n_figures: int) -> int:
    """Start the drawing processes for a report of ``n_figures`` figures, before the sweep's
    work, so that their imports overlap it. Returns how many run (0: the report draws in this
    process). Call :func:`stop` when done (the CLI does)."""
    global _pool, _workers
    if _pool is not None:
        return _workers
    from lipmjax.runtime import envvars

    # in a multi-process sweep only process 0 draws
    n = workers_for(n_figures) if envvars.read("LIPMJAX_PROCESS_ID") in (None, 0) else 0
    if n == 0:
        return 0
    import multiprocessing

    # spawn, never fork: JAX's threads may hold locks at fork time
    _pool = ProcessPoolExecutor(n, mp_context=multiprocessing.get_context("spawn"),
                                initializer=_warm_up)
    _workers = n
    for _ in range(n):  # the pool starts its processes as tasks arrive
        _pool.submit(_ready)
    return n


def stop(kill: bool = False) -> None:
    """Stop the drawing processes (idempotent): a figure still being drawn is finished, then
    the workers are terminated, so that none holds the process open. What a worker may still
    be doing then is its warm-up (:func:`start` began it; importing matplotlib took 10 s on
    this project's loaded 2-core machine), which a plain shutdown of the pool waited for after
    the sweep's tables and figures were written (BENCHMARKS.md). ``kill``: at once, without
    waiting for a figure in progress either (the sweep failed or was interrupted)."""
    global _pool, _workers
    if _pool is not None:
        if not kill:
            wait(_figures)  # draw() waits for its figures: none is left unless it was cut short
        # the executor has no public way before Python 3.14 (terminate_workers)
        for proc in list((getattr(_pool, "_processes", None) or {}).values()):
            proc.terminate()
        _pool.shutdown(wait=True, cancel_futures=True)
    _figures.clear()
    _pool, _workers = None, 0


def render(job: Figure, out: Path, formats: list[str]) -> tuple[list[str], int]:
    """Draw one figure and save it in each format into ``out``; the file names and the id of
    the process that drew it."""
    from lipmjax.viz import plotting

    fig = getattr(plotting, job.plot)(*job.args, **job.kwargs)
    names = []
    for ext in formats:
        fig.savefig(Path(out) / f"{job.stem}.{ext}", dpi=DPI)
        names.append(f"{job.stem}.{ext}")
    plotting.plt.close(fig)
    return names, os.getpid()


def draw(jobs: list[Figure], out: Path, formats: list[str]) -> list[str]:
    """Draw ``jobs`` (on the started workers, if any, else here) and return the written file
    names in the jobs' order."""
    futures: dict[int, Future] = {}
    # more figures than workers: this process draws every (workers + 1)-th one too
    here = _workers + 1 if len(jobs) > _workers else 0
    for i, job in enumerate(jobs):
        if _pool is not None and not (here and (i + 1) % here == 0):
            try:
                futures[i] = _pool.submit(render, job, out, formats)
                _figures.append(futures[i])
            except BrokenProcessPool:  # a worker died earlier: the rest is drawn here
                break
    done = {i: render(job, out, formats) for i, job in enumerate(jobs) if i not in futures}
    for i, future in futures.items():
        try:
            done[i] = future.result()
        except BrokenProcessPool:  # the worker died (killed, out of memory): draw it here
            done[i] = render(jobs[i], out, formats)
    DRAWN_BY.clear()
    DRAWN_BY.update({job.stem: done[i][1] for i, job in enumerate(jobs)})
    return [name for i in range(len(jobs)) for name in done[i][0]]


def figure_count(cfg, formats: list[str] | None = None) -> int:
    """How many figures the report of the sweep ``cfg`` draws in ``formats`` (default: the
    config's; the boundary figure counted whenever boundary mode is on)."""
    from lipmjax.scenarios.axes import default_maps

    if not (cfg.plot.formats if formats is None else formats):
        return 0
    maps = len(cfg.plot.maps) or len(default_maps(cfg))
    return maps + 2 * bool(cfg.sensitivity.gains) + int(cfg.boundary.enabled)
