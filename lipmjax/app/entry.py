"""The console script ``lipmjax``: :func:`lipmjax.app.cli.main` with clean interruptions.

Ctrl-C (SIGINT) or SIGTERM at any stage (while importing, compiling, running, writing the
tables, in boundary mode or drawing the report) ends the process with exit code 130 and one
message, never a traceback or a crash: the signal becomes a ``KeyboardInterrupt`` in the main
thread, each command's handler says what was kept (a sweep: its finished chunks, a tune run:
its checkpoint) and how to resume (the same command again), and the process then exits at once
without the interpreter's teardown, during which XLA's compilation threads still running could
fault (a segmentation fault, exit 139, after the message). A second signal during the clean-up
exits at once: what a command writes is written atomically (a temporary file, then a rename), so
an exit at any instant loses at most the chunk or the evaluation in flight.

This module imports nothing but the standard library before the handlers are in place (a
signal before that, while the interpreter itself starts, has its default action).
"""

from __future__ import annotations

import os
import signal
import sys

INTERRUPTED = 130  # exit code of an interrupted command (128 + SIGINT, as shells report)
_STATE = {"signals": 0}


# [s] a signal that arrived inside a callback whose exceptions Python ignores is delivered
# again this much later (a few bytecodes of the callback are left; no user waits on 10 ms)
REDELIVER_S = 0.01


def _in_gc_callback(frame) -> bool:
    import gc

    codes = {getattr(cb, "__code__", None) for cb in gc.callbacks}
    while frame is not None:
        if frame.f_code in codes:
            return True
        frame = frame.f_back
    return False


def _redeliver(signum: int) -> None:
    """Send ``signum`` to this process again shortly, from a helper thread: the interrupt is
    then raised at a later safe point of the main thread."""
    import threading

    timer = threading.Timer(REDELIVER_S, os.kill, (os.getpid(), signum))
    timer.daemon = True
    timer.start()


def _on_signal(signum, frame) -> None:
    if _in_gc_callback(frame):  # JAX's garbage-collection callback: an exception is lost there
        _redeliver(signum)
        return
    _STATE["signals"] += 1
    if _STATE["signals"] > 1:  # a second Ctrl-C (or SIGTERM) during the clean-up: stop now
        os.write(2, b"\nlipmjax: interrupted again: exiting now\n")
        os._exit(INTERRUPTED)
    raise KeyboardInterrupt


def _unraisable(info) -> None:
    """Python runs a signal handler at the next safe point, which may be inside a callback whose
    exceptions it ignores (JAX's garbage-collection callback, which :func:`_on_signal` detects,
    or a finaliser): there the ``KeyboardInterrupt`` would be printed as "Exception ignored ...
    Traceback" and lost. Deliver it again instead (the same signal: not a second one)."""
    if isinstance(info.exc_value, KeyboardInterrupt):
        _STATE["signals"] -= 1  # the same signal, raised again: not a second one
        _redeliver(signal.SIGINT)
        return
    _DEFAULT_UNRAISABLE(info)


_DEFAULT_UNRAISABLE = sys.unraisablehook


def install_handlers() -> None:
    """SIGINT and SIGTERM raise ``KeyboardInterrupt`` in the main thread (also where the parent
    ignores SIGINT, as a shell's background job does), a second one exits at once; an interrupt
    that lands in a callback whose exceptions Python ignores is raised again (:func:`_unraisable`)."""
    signal.signal(signal.SIGINT, _on_signal)
    signal.signal(signal.SIGTERM, _on_signal)
    sys.unraisablehook = _unraisable


# commands that take more than a second (importing lipmjax imports JAX: seconds): the console
# script prints a stage line for them before any import, then each prints one before each long
# step (compiling, running, drawing)
LONG_COMMANDS = ("rollout", "sweep", "replay", "tune", "gap", "plot", "figures")


def first_stage(argv: list[str]) -> str | None:
    """The stage line printed at once for ``argv`` (the arguments after ``lipmjax``), or None
    (a short command, ``--help``, ``--version``)."""
    if any(a in ("-h", "--help", "--version") for a in argv):
        return None
    command = next((a for a in argv if not a.startswith("-")), None)
    if command not in LONG_COMMANDS:
        return None
    what = " (dry run)" if command == "sweep" and "--dry-run" in argv else ""
    return f"lipmjax: {command}{what}: starting (importing JAX takes a few seconds)"


def run() -> None:
    """The ``lipmjax`` command."""
    install_handlers()
    try:
        line = first_stage(sys.argv[1:])
        if line:
            print(line, file=sys.stderr, flush=True)
        from lipmjax.app.cli import main

        rc = main()
    except KeyboardInterrupt:  # while importing, or outside any command's own handler
        print("\nlipmjax: interrupted", file=sys.stderr)
        rc = INTERRUPTED
    _exit(rc)


def _exit(rc: int) -> None:
    try:
        sys.stdout.flush()
        sys.stderr.flush()
    except (KeyboardInterrupt, OSError):  # a closed pipe, or a signal while flushing
        pass
    if rc == INTERRUPTED or _STATE["signals"]:
        os._exit(INTERRUPTED)  # no teardown: XLA's threads may still be compiling
    sys.exit(rc)


if __name__ == "__main__":
    run()
