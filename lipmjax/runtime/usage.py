"""What the user typed, and the error that says it is wrong: :class:`UsageError` (printed by
the command line as ``lipmjax: error: ...``, exit code 2), the ``--set`` text of a value and a
JSON file read with a message instead of a traceback. No JAX: the command line's checks and the
layers above read these before JAX starts."""

from __future__ import annotations

import json
from pathlib import Path


class UsageError(Exception):
    """Bad command-line input; printed as ``lipmjax: error: ...`` with exit code 2."""


def set_text(key: str, value: object) -> str:
    """A ``--set`` item as the user may have typed it: ``--set robot.z0=[0.26,0.3]``."""
    return f"--set {key}={json.dumps(value, separators=(',', ':'))}"


def read_json(path: str | Path, rebuild: str) -> dict:
    """A JSON file (a sweep's ``manifest.json``), or a :class:`UsageError` saying it is missing
    or unreadable and how to rebuild it (``rebuild``, a sentence)."""
    path = Path(path)
    if not path.is_file():
        raise UsageError(f"'{path}' does not exist; {rebuild}")
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise UsageError(f"'{path}' is not readable JSON ({err}); {rebuild}") from None
