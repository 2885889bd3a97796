"""The one host boundary (STYLE.md rule 6): device arrays become tidy pandas DataFrames here.

Plotting takes these DataFrames and never imports JAX.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from lipmjax.outcome import Criterion

def trace_frame(trace) -> pd.DataFrame:
    """One row per control tick of a recorded rollout (``lipmjax.rollout.Trace``)."""
    a = lambda x: np.asarray(x)  # noqa: E731
    cmd = trace.command
    fp = a(trace.foot_pos)
    cols = {
        "t": a(trace.t),
        "com_x": a(trace.com_pos)[:, 0], "com_y": a(trace.com_pos)[:, 1],
        "com_vx": a(trace.com_vel)[:, 0], "com_vy": a(trace.com_vel)[:, 1],
        "icp_x": a(cmd.icp)[:, 0], "icp_y": a(cmd.icp)[:, 1],
        "zmp_des_x": a(cmd.zmp_des)[:, 0], "zmp_des_y": a(cmd.zmp_des)[:, 1],
        "zmp_x": a(cmd.zmp)[:, 0], "zmp_y": a(cmd.zmp)[:, 1],
        "left_x": fp[:, 0, 0], "left_y": fp[:, 0, 1], "left_z": fp[:, 0, 2],
        "right_x": fp[:, 1, 0], "right_y": fp[:, 1, 1], "right_z": fp[:, 1, 2],
        "pivot": a(trace.pivot), "phi": a(cmd.phi), "theta": a(cmd.theta),
        "force_x": a(trace.force)[:, 0], "force_y": a(trace.force)[:, 1],
        "fell": a(trace.fell),
    }
    return pd.DataFrame(cols)


def outcome_record(out, impulse) -> dict:
    """A scalar (unbatched) outcome as a plain dict of Python values (JSON-ready)."""
    fell = bool(np.asarray(out.fell))
    return {
        "fell": fell,
        "fall_time": float(np.asarray(out.fall_time)) if fell else None,
        "criterion": Criterion(int(np.asarray(out.criterion))).name.lower(),
        "steps": int(np.asarray(out.steps)),
        "zmp_sat_time": float(np.asarray(out.zmp_sat_time)),
        "peak_icp_out": float(np.asarray(out.peak_icp_out)),
        "peak_width": float(np.asarray(out.peak_width)),
        "regained": bool(np.asarray(out.regained)),
        "impulse": float(impulse),
    }


def outcome_columns(out, impulse) -> dict[str, np.ndarray]:
    """A batched outcome as columns (fall_time NaN where no fall; criterion as names)."""
    fell = np.asarray(out.fell)
    names = np.array([c.name.lower() for c in Criterion])
    return {
        "fell": fell,
        "fall_time": np.where(fell, np.asarray(out.fall_time, np.float64), np.nan),
        "criterion": names[np.asarray(out.criterion)],
        "steps": np.asarray(out.steps),
        "zmp_sat_time": np.asarray(out.zmp_sat_time, np.float64),
        "peak_icp_out": np.asarray(out.peak_icp_out, np.float64),
        "peak_width": np.asarray(out.peak_width, np.float64),
        "regained": np.asarray(out.regained),
        "impulse_delivered": np.asarray(impulse, np.float64),
    }
