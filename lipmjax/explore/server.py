"""``lipmjax explore DIR [DIR ...]``: the maps of one or more sweeps in a local web page
(Starlette, served by uvicorn); a click on a cell replays its push for every method of the
sweep through :func:`lipmjax.sweep.replay.replay_row`, the code path of ``lipmjax replay``, and
checks the outcome against the stored row bit for bit."""

from __future__ import annotations

import socket
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from lipmjax.core.outcome import Criterion
from lipmjax.explore.data import load_sweep, page_data
from lipmjax.explore.page import render
from lipmjax.explore.rigid import rendered_frames, stick_frames
from lipmjax.io.saved import read_table
from lipmjax.runtime.usage import UsageError
from lipmjax.runtime.xla_flags import avoid_mjx_cpu_deadlock
from lipmjax.sweep.replay import compare, replay_row, scalar

# the trace columns the page draws (lipmjax.io.results.trace_frame)
FRAME_COLUMNS = ("t", "com_x", "com_y", "zmp_x", "zmp_y", "icp_x", "icp_y", "left_x", "left_y",
                 "left_z", "right_x", "right_y", "right_z", "force_x", "force_y", "fell")


class Sweep:
    """One folder of the explorer: its manifest, config, and (read at the first replay) the
    result rows."""

    def __init__(self, folder: Path):
        self.folder = Path(folder)
        self.manifest, self.cfg, self.cells = load_sweep(self.folder)
        self._rows: pd.DataFrame | None = None
        self.chunks: dict = {}  # each replayed chunk's outcome (lipmjax.sweep.replay.replay_row)

    def rows(self) -> pd.DataFrame | None:
        """The result rows (None for a sweep run with ``table = "cells"``)."""
        if self._rows is None and (self.folder / "results.parquet").exists():

            self._rows = read_table(self.folder, "results.parquet", self.manifest)
        return self._rows

    def stored(self, method: str, scenario: int) -> tuple[pd.Series, dict | None]:
        """The stored row of ``scenario`` (replica 0) of ``method`` and None; in cells mode
        (no rows: the cell's counts only) the cell as the row to replay (replica 0) and its
        counts {"n", "no_fall"}."""
        rows = self.rows()
        if rows is not None:
            hit = rows[(rows["method"] == method) & (rows["scenario"] == scenario)
                       & (rows["replica"] == 0)]
            if len(hit) != 1:
                raise UsageError(f"{self.folder}: no stored row for method {method}, scenario "
                                 f"{scenario}, replica 0")
            return hit.iloc[0], None
        cells = self.cells
        hit = cells[(cells["method"] == method) & (cells["scenario"] == scenario)]
        if len(hit) != 1:
            raise UsageError(f"{self.folder}: no cell for method {method}, scenario {scenario}")
        cell = hit.iloc[0]
        stored = cell.copy()
        stored["replica"] = 0
        return stored, {"n": int(cell["n"]), "no_fall": int(cell["no_fall"])}


_LOCK = threading.Lock()  # one replay at a time: JAX's x64 flag is global


def replay_cell(sweep: Sweep, scenario: int) -> dict:
    """Replay ``scenario`` (replica 0) for every method of ``sweep`` with a recorded trace:
    {"methods": {method: {"stored", "replayed", "equal", "differences", "frame", ...}},
    "equal", "replay_s", ...} (JSON-ready). ``equal``: the replayed outcome against the stored
    row, every column bit for bit; in cells mode (counts only) the label against the cell's
    where the cell holds one push, else None (nothing stored to compare with), and
    ``consistent``: the replayed label is one the cell's counts allow. Where the sweep is
    rigid-body (MJX), per method ``rigid``: the stick figure's points over time
    (:func:`lipmjax.explore.rigid.stick_frames`), and ``rendered``: MuJoCo's pictures of the
    same states or a note why there are none (:func:`lipmjax.explore.rigid.rendered_frames`;
    ``replay_s`` excludes it, ``rendered["render_s"]`` times it)."""
    import jax

    cfg = sweep.cfg
    out: dict[str, Any] = {"scenario": int(scenario), "methods": {}, "backend": cfg.sweep.backend,
           "mode": "cells" if sweep.rows() is None else "scenarios"}
    states: dict[str, np.ndarray] = {}
    t0 = time.perf_counter()
    with _LOCK:
        before = jax.config.jax_enable_x64  # type: ignore[attr-defined]  # (flags are not in jax's stubs)
        if cfg.sweep.x64:
            jax.config.update("jax_enable_x64", True)
        try:
            for method in cfg.sweep.methods:
                stored, cell = sweep.stored(method, scenario)
                res = replay_row(cfg, sweep.manifest, stored, record=True, cache=sweep.chunks)
                replayed = {k: scalar(v) for k, v in res["outcome"].items()}
                entry = {"replayed": replayed, "fell": bool(replayed["fell"]),
                         "engine": res["engine"]}
                if cell is None:
                    diff = compare(stored, replayed)
                    if res["onset_applied"] != float(stored["onset_applied"]):
                        diff["onset_applied"] = (float(stored["onset_applied"]),
                                                 res["onset_applied"])
                    entry["stored"] = {c: scalar(stored[c]) for c in replayed
                                       if c in stored.index}
                    entry["equal"] = not diff
                else:  # cells mode: the cell's counts; its label where it holds one push
                    fell = bool(replayed["fell"])
                    entry["cell"] = cell
                    entry["consistent"] = (cell["n"] - cell["no_fall"] >= 1 if fell
                                           else cell["no_fall"] >= 1)
                    entry["stored"] = ({"fell": cell["no_fall"] == 0} if cell["n"] == 1
                                       else {})
                    diff = {c: (v, replayed[c]) for c, v in entry["stored"].items()
                            if v != replayed[c]}
                    entry["equal"] = not diff if entry["stored"] else None
                entry["differences"] = {c: {"stored": a, "replayed": b}
                                        for c, (a, b) in diff.items()}
                frame = res["frame"]
                entry["frame"] = {c: np.asarray(frame[c]).tolist() for c in FRAME_COLUMNS}
                if "qpos" in res:
                    entry["rigid"] = stick_frames(res["qpos"])
                    states[method] = res["qpos"]
                out["methods"][method] = entry
        finally:
            jax.config.update("jax_enable_x64", before)
    out["replay_s"] = time.perf_counter() - t0
    if states:  # the rigid robot: MuJoCo's own pictures of the same states, where it can render
        out["rendered"] = rendered_frames(states)
    checks = [m["equal"] for m in out["methods"].values() if m["equal"] is not None]
    out["equal"] = all(checks) if checks else None
    if out["mode"] == "cells":
        out["consistent"] = all(m["consistent"] for m in out["methods"].values())
    out["z0"] = float(np.asarray(cfg.base_params().robot.z0))

    out["criteria"] = ("fall criteria (checked every tick; the first that fires is the one "
                       "named): " + ", ".join(c.name.lower() for c in Criterion if c.value))
    return out


def create_app(folders: list[Path]):
    """The Starlette application serving the page of ``folders`` and their replays."""
    from starlette.applications import Starlette
    from starlette.concurrency import run_in_threadpool
    from starlette.requests import Request
    from starlette.responses import HTMLResponse, JSONResponse
    from starlette.routing import Route

    sweeps = [Sweep(f) for f in folders]
    data = page_data(folders, replay=True)
    page = render(data, "lipmjax explorer: " + ", ".join(s["label"] for s in data["sweeps"]))

    async def index(request: Request):
        return HTMLResponse(page)

    async def replay(request: Request):
        try:
            body = await request.json()
            index, scenario = int(body["sweep"]), int(body["scenario"])
            sweep = sweeps[index]
        except (ValueError, KeyError, TypeError, IndexError):
            return JSONResponse({"error": "expected {\"sweep\": index, \"scenario\": id}"}, 400)
        try:
            return JSONResponse(await run_in_threadpool(replay_cell, sweep, scenario))
        except UsageError as err:
            return JSONResponse({"error": str(err)}, 404)

    return Starlette(routes=[Route("/", index), Route("/api/replay", replay, methods=["POST"])])


def bind(host: str, port: int) -> socket.socket:
    """A listening socket on ``host``:``port`` (0: any free port), or a UsageError."""
    sock = socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind((host, port))
    except OSError as err:
        sock.close()
        raise UsageError(f"--host {host} --port {port}: cannot listen there ({err.strerror}); "
                         "choose another --port (0: any free port)") from None
    sock.listen(64)
    return sock


def serve(app, sock: socket.socket, log_level: str = "warning"):
    """A uvicorn server for ``app`` on ``sock`` (call ``.run(sockets=[sock])``)."""
    import uvicorn

    return uvicorn.Server(uvicorn.Config(app, log_level=log_level, lifespan="off"))


def cmd_explore(args) -> int:
    folders = [Path(f) for f in args.results_dirs]
    sweeps = [load_sweep(f) for f in folders]  # every folder checked first (UsageError)
    if not 0 <= args.port <= 65535:
        raise UsageError(f"--port {args.port}: must be 0..65535 (0: any free port)")
    if any(cfg.sweep.backend == "mjx" for _, cfg, _ in sweeps):

        avoid_mjx_cpu_deadlock()  # before JAX starts, as lipmjax replay does
    app = create_app(folders)
    sock = bind(args.host, args.port)
    port = sock.getsockname()[1]
    url = f"http://{'[' + args.host + ']' if ':' in args.host else args.host}:{port}/"
    print(f"lipmjax explore: serving {', '.join(map(str, folders))} at {url} (Ctrl-C stops)",
          flush=True)
    if not args.no_browser:
        import webbrowser

        threading.Timer(0.5, webbrowser.open, (url,)).start()
    server = serve(app, sock)
    try:
        server.run(sockets=[sock])
    except KeyboardInterrupt:
        pass
    finally:
        sock.close()
    print("lipmjax explore: stopped", file=sys.stderr)
    return 0
