"""Host-side helpers shared by the command-line entry points (``lipmjax.cli`` and
``lipmjax.sweep.cli``): the usage error and the parsers of ``--set`` and ``--devices``.

Both CLI modules import this one and never each other (``lipmjax.cli`` only dispatches to
``lipmjax.sweep.cli`` lazily), so it imports nothing from JAX or from the CLIs.
"""

from __future__ import annotations

import json
from collections.abc import Sequence


class UsageError(Exception):
    """Bad command-line input; printed as ``lipmjax: error: ...`` with exit code 2."""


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
