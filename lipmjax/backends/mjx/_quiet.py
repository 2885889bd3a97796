"""Import ``mujoco.mjx`` without its import-time prints on stdout.

mujoco.mjx prints "Failed to import warp: ..." and "Failed to import mujoco_warp: ..." on
*stdout* when its optional Warp implementation is not installed (mujoco/mjx/warp/__init__.py,
at import). lipmjax uses MJX's JAX implementation only, never Warp, and stdout belongs to the
CLI (``--json`` must be the only thing on it): those two lines are dropped, anything else the
import prints goes to stderr. Imported first by :mod:`lipmjax.backends.mjx`.
"""

import contextlib
import io
import sys

WARP_NOISE = ("Failed to import warp:", "Failed to import mujoco_warp:")

with contextlib.redirect_stdout(io.StringIO()) as _printed:
    import mujoco.mjx  # noqa: F401
for _line in _printed.getvalue().splitlines():
    if _line.strip() and not _line.startswith(WARP_NOISE):
        print(_line, file=sys.stderr)
