"""Host-side helpers shared by the command-line entry points (``lipmjax.app.cli`` and
``lipmjax.app.sweep_cli``): the usage error, the parsers of ``--set`` and ``--devices``, the
checks of output folders and files (before any work), reading a manifest with a message
instead of a traceback, and the version line.

Both CLI modules import this one and never each other (``lipmjax.app.cli`` only dispatches to
``lipmjax.app.sweep_cli`` lazily), so it imports nothing from JAX or from the CLIs.
"""

from __future__ import annotations

import argparse
import json
import os
from collections.abc import Sequence
from pathlib import Path

from lipmjax.runtime.usage import UsageError, read_json, set_text  # noqa: F401 - the CLI's helpers


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """Help with every option's default (none shown for flags, lists and unset options: their
    help says what happens without them), and epilogs (the examples) printed as written."""

    def _get_help_string(self, action):
        if action.default in (None, False, []) or isinstance(action, argparse._VersionAction):
            return action.help
        return super()._get_help_string(action)


def parse_assignments(items: Sequence[str]) -> dict[str, object]:
    """``key=value`` strings (values as JSON, else as strings) -> dict; errors name the item."""
    out: dict[str, object] = {}
    for item in items:
        key, sep, raw = item.partition("=")
        if not sep or not key:
            raise UsageError(f"--set {item!r}: expected key=value")
        try:
            out[key.strip()] = json.loads(raw)
        except json.JSONDecodeError:
            out[key.strip()] = raw
    return out


def stage(text: str) -> None:
    """A stage line on stderr (``lipmjax: TEXT``), flushed at once: a long command says what
    it does within a second of starting, before the imports and compilations that take long."""
    import sys

    print(f"lipmjax: {text}", file=sys.stderr, flush=True)


def print_notes(notes: Sequence[str]) -> None:
    """Print ``lipmjax: note: ...`` on stderr for each note (a value one source overrides in
    another: a ``--set`` over the config file, ``--params`` or ``--magnitude``)."""
    import sys

    for note in notes:
        print(f"lipmjax: note: {note}", file=sys.stderr)


def parse_device_ids(text: str | None) -> list[int] | None:
    """``--devices "0,1"`` -> [0, 1]; None or empty -> None (all local devices)."""
    if not text:
        return None
    try:
        return [int(t) for t in text.split(",") if t.strip()]
    except ValueError:
        raise UsageError(
            f"--devices {text!r}: expected comma-separated integers, e.g. 0,1"
        ) from None


def check_output_dir(path: str | Path, field: str) -> Path:
    """``path`` as an output folder: an existing writable folder, or one that can be created
    (its nearest existing ancestor is a writable folder). Raises :class:`UsageError` naming
    ``field`` (e.g. ``--out``), the path and what is wrong, before any work starts."""
    path = Path(path)
    if path.exists():
        if not path.is_dir():
            raise UsageError(f"{field} '{path}': is a file, not a folder; give a folder (it is "
                             "created if missing)")
        if not os.access(path, os.W_OK | os.X_OK):
            raise UsageError(f"{field} '{path}': folder is not writable; give a writable folder")
        return path
    parent = path.absolute().parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise UsageError(f"{field} '{path}': cannot be created, '{parent}' is a file, not a "
                         "folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise UsageError(f"{field} '{path}': cannot be created, folder '{parent}' is not "
                         "writable")
    return path


def check_figure_file(path: str | Path, field: str) -> Path:
    """``path`` as a figure file matplotlib can write: its folder exists and is writable and
    its extension is one of matplotlib's formats. Raises :class:`UsageError` (before the
    simulation, not after it)."""
    from matplotlib.backend_bases import FigureCanvasBase

    path = Path(path)
    formats = sorted(FigureCanvasBase.get_supported_filetypes())
    ext = path.suffix.lower().lstrip(".")
    if ext not in formats:
        shown = f"extension '.{ext}'" if ext else "no extension"
        raise UsageError(f"{field} '{path}': {shown}; must end in one of "
                         + ", ".join(f".{f}" for f in formats))
    folder = path.parent
    if path.is_dir():
        raise UsageError(f"{field} '{path}': is a folder; give a file name, e.g. {path / 'loci.png'}")
    if not folder.is_dir():
        raise UsageError(f"{field} '{path}': folder '{folder}' does not exist; create it first")
    if not os.access(folder, os.W_OK | os.X_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise UsageError(f"{field} '{path}': not writable")
    return path


def version_text() -> str:
    """``lipmjax X (jax Y, jaxlib Z, mujoco W, python V)`` from the installed packages'
    metadata (no import of JAX); a source checkout that is not installed shows
    ``lipmjax.__version__``."""
    import platform
    from importlib.metadata import PackageNotFoundError, version

    def of(name: str) -> str | None:
        try:
            return version(name)
        except PackageNotFoundError:
            return None

    own = of("lipmjax")
    if own is None:
        from lipmjax import __version__ as own
    deps = ", ".join(f"{n} {v}" for n in ("jax", "jaxlib", "mujoco", "mujoco-mjx")
                     if (v := of(n)) is not None)
    return f"lipmjax {own} ({deps}, python {platform.python_version()})"


def outcome_line(rec: dict) -> str:
    """One line of a rollout's outcome (``rec``: :func:`lipmjax.io.results.outcome_record`)."""
    state = f"FELL at {rec['fall_time']:.2f} s ({rec['criterion']})" if rec["fell"] else "no fall"
    return (f"{rec['method']:>9}: {state}; {rec['steps']} steps; impulse {rec['impulse']:.3f} N s; "
            f"cycle regained: {rec['regained']}")
