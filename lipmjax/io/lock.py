"""The output folder's lock: one sweep at a time writes into a folder.

``OUT/.lock`` is held with ``flock`` (the ``filelock`` library) for the whole run, and
``OUT/lock.json`` beside it says who holds it (pid, host, command, start time), so that a
second sweep into the folder is refused at once naming the running process. The kernel
releases a ``flock`` when its process dies, so a lock left by a killed run is free: the next
run takes it over (and says so, naming the dead holder). ``flock`` guards processes of one
machine; across machines it holds only where the shared filesystem honours it (docs/multihost.md).
In a multi-process run (``jax.distributed``) only process 0 takes the lock
(docs/multihost.md). Pure Python: no JAX.
"""

from __future__ import annotations

import json
import os
import platform
import sys
import time
from pathlib import Path

LOCK = ".lock"
SIDECAR = "lock.json"


class FolderInUse(RuntimeError):
    """The output folder is locked by a running sweep."""


def holder(out: Path) -> dict | None:
    """The sidecar of ``out`` (who holds or last held its lock), or None."""
    try:
        return json.loads((Path(out) / SIDECAR).read_text())
    except (OSError, ValueError):
        return None


def describe(info: dict | None) -> str:
    if not info:
        return "another process (it left no lock.json)"
    cmd = " ".join(info.get("command", []))
    return (f"process {info.get('pid')} on host {info.get('host')} since {info.get('started')} "
            f"({cmd})")


def _in_use_message(out: Path, info: dict | None) -> str:
    return (f"output folder '{out}' is in use by another sweep: {describe(info)}; wait for it "
            "to finish, stop it, or choose another --out")


def check_free(out: Path) -> None:
    """Raise :class:`FolderInUse` if a running sweep holds ``out``'s lock (without taking it)."""
    from filelock import FileLock, Timeout

    if not (Path(out) / LOCK).exists():
        return
    lock = FileLock(str(Path(out) / LOCK))
    try:
        lock.acquire(timeout=0)
    except Timeout:
        raise FolderInUse(_in_use_message(out, holder(out))) from None
    lock.release()


class FolderLock:
    """Context manager holding ``out``'s lock; refuses with :class:`FolderInUse` at once if a
    live sweep holds it; takes over a stale one (``log`` says whose)."""

    def __init__(self, out: Path, log=None):
        self.out = Path(out)
        self.log = log or (lambda msg: print(msg, file=sys.stderr))
        self._lock = None

    def __enter__(self):
        from filelock import FileLock, Timeout

        self.out.mkdir(parents=True, exist_ok=True)
        old = holder(self.out)
        self._lock = FileLock(str(self.out / LOCK))
        try:
            self._lock.acquire(timeout=0)
        except Timeout:
            raise FolderInUse(_in_use_message(self.out, old)) from None
        here = platform.node()
        if old and not (old.get("host") == here and old.get("pid") == os.getpid()):
            if not old.get("released"):
                self.log(f"lipmjax: taking over the stale lock of '{self.out}' left by "
                         f"{describe(old)}, which no longer runs")
        info = {"pid": os.getpid(), "host": here, "command": sys.argv,
                "started": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
        tmp = self.out / f"{SIDECAR}.tmp{os.getpid()}"
        tmp.write_text(json.dumps(info, indent=1))
        os.replace(tmp, self.out / SIDECAR)
        return self

    def __exit__(self, *exc):
        info = holder(self.out) or {}
        if info.get("pid") == os.getpid():
            info["released"] = time.strftime("%Y-%m-%dT%H:%M:%S%z")
            tmp = self.out / f"{SIDECAR}.tmp{os.getpid()}"
            tmp.write_text(json.dumps(info, indent=1))
            os.replace(tmp, self.out / SIDECAR)
        self._lock.release()
        return False
