"""The environment variables lipmjax reads: one table, each parsed with a clear error.

Every ``LIPMJAX_*`` variable is read here, and nowhere else: :func:`read` returns its parsed
value (None when unset or empty) or raises :class:`EnvError` naming the variable, its value and
what is allowed. The CLI checks them all (:func:`check_all`) before any work, so a bad value is
an exit code 2 with one line, not a traceback deep inside a sweep. Pure Python (no JAX): it runs
before JAX starts. Variables of other projects (``XLA_FLAGS``, ``JAX_*``, ``MUJOCO_GL``) are
theirs to parse.
"""

from __future__ import annotations

import dataclasses
import difflib
import os
from collections.abc import Callable, Mapping

PREFIX = "LIPMJAX_"


class EnvError(ValueError):
    """An environment variable lipmjax reads holds a value it does not allow."""


@dataclasses.dataclass(frozen=True)
class EnvVar:
    """One environment variable.

    Attributes:
      name: the variable, e.g. ``LIPMJAX_CPU_DEVICES``.
      allowed: what its value may be, in words (for errors and docs).
      meaning: what it does (docs).
      parse: the value text -> the parsed value; raises ValueError when not allowed.
    """

    name: str
    allowed: str
    meaning: str
    parse: Callable[[str], object]


def _int_at_least(low: int) -> Callable[[str], int]:
    def parse(text: str) -> int:
        value = int(text.strip())  # ValueError for anything but an integer
        if value < low:
            raise ValueError(text)
        return value

    return parse


def _zero_or_one(text: str) -> bool:
    if text.strip() not in ("0", "1"):
        raise ValueError(text)
    return text.strip() == "1"


def _host_port(text: str) -> str:
    host, sep, port = text.strip().rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ValueError(text)
    return text.strip()


VARIABLES: dict[str, EnvVar] = {v.name: v for v in (
    EnvVar("LIPMJAX_CPU_DEVICES", "an integer >= 1",
           "XLA CPU devices a sweep shards over (unset: one per core; ignored when XLA_FLAGS "
           "sets xla_force_host_platform_device_count)", _int_at_least(1)),
    EnvVar("LIPMJAX_FIGURE_WORKERS", "an integer >= 0",
           "processes that draw a sweep's figures beside the main one, started before the "
           "sweep's work (unset: one per figure, at most one per core and at most 4; 0: every "
           "figure drawn in the main process)", _int_at_least(0)),
    EnvVar("LIPMJAX_COORDINATOR", "host:port (port 1-65535)",
           "multi-host sweeps: the jax.distributed coordinator (docs/multihost.md); needs "
           "LIPMJAX_NUM_PROCESSES and LIPMJAX_PROCESS_ID", _host_port),
    EnvVar("LIPMJAX_NUM_PROCESSES", "an integer >= 1",
           "multi-host sweeps: how many processes take part (with LIPMJAX_COORDINATOR)",
           _int_at_least(1)),
    EnvVar("LIPMJAX_PROCESS_ID", "an integer in [0, LIPMJAX_NUM_PROCESSES)",
           "multi-host sweeps: this process' index (with LIPMJAX_COORDINATOR)", _int_at_least(0)),
    EnvVar("LIPMJAX_DISTRIBUTED", "0 or 1",
           "1: jax.distributed.initialize() detects the cluster by itself (docs/multihost.md)",
           _zero_or_one),
)}


def read(name: str, environ: Mapping[str, str] | None = None):
    """The parsed value of the variable ``name`` (None when unset or empty); raises
    :class:`EnvError` naming the variable, the value and what is allowed."""
    var = VARIABLES[name]
    text = (os.environ if environ is None else environ).get(name, "")
    if not text.strip():
        return None
    try:
        return var.parse(text)
    except ValueError:
        raise EnvError(f"environment variable {name} = {text!r}: must be {var.allowed} "
                       f"({var.meaning})") from None


def check_all(environ: Mapping[str, str] | None = None) -> list[str]:
    """Parse every variable of :data:`VARIABLES` and the rules between them; raise
    :class:`EnvError` on the first bad one. Returns warnings (unknown ``LIPMJAX_*`` names,
    with a did-you-mean) for the caller to print."""
    env = os.environ if environ is None else environ
    values = {name: read(name, env) for name in VARIABLES}
    if values["LIPMJAX_COORDINATOR"] is not None:
        for name in ("LIPMJAX_NUM_PROCESSES", "LIPMJAX_PROCESS_ID"):
            if values[name] is None:
                raise EnvError(f"environment variable {name} is not set: LIPMJAX_COORDINATOR = "
                               f"{env['LIPMJAX_COORDINATOR']!r} needs it ({VARIABLES[name].allowed})")
        n, i = values["LIPMJAX_NUM_PROCESSES"], values["LIPMJAX_PROCESS_ID"]
        if i >= n:
            raise EnvError(f"environment variable LIPMJAX_PROCESS_ID = {env['LIPMJAX_PROCESS_ID']!r}: "
                           f"must be in [0, {n}) (LIPMJAX_NUM_PROCESSES = {n})")
    warnings = []
    for name in sorted(env):
        if name.startswith(PREFIX) and name not in VARIABLES:
            close = difflib.get_close_matches(name, VARIABLES, n=1)
            hint = f" (did you mean {close[0]}?)" if close else ""
            warnings.append(f"environment variable {name} is not one lipmjax reads{hint}; "
                            f"it reads {', '.join(VARIABLES)}")
    return warnings


def markdown_table() -> str:
    """The variables as a Markdown table (docs/sweeps.md)."""
    lines = ["| variable | allowed | what it does |", "|---|---|---|"]
    lines += [f"| `{v.name}` | {v.allowed} | {v.meaning} |" for v in VARIABLES.values()]
    return "\n".join(lines)
