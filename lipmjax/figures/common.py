"""What every figure shares: the parameters of the paper's pictures (one table, each value
with the reason for it), :class:`Figure` (a figure with its caption) and :func:`_save`."""

from __future__ import annotations

import dataclasses
import math
import textwrap
from pathlib import Path
from typing import Any

import jax.numpy as jnp
import matplotlib.pyplot as plt
import numpy as np

from lipmjax.core.params import Params, as_arrays

# ------------------------------------------------------------------------ parameters
# Fig. 2: eq. (9) integrated by RK4 (the continuous system the paper draws; the controller's
# 0.01 s zero-order hold makes a slightly larger cycle, docs/model.md).
FIG2_RHOS = (1.0, 0.6)  # rho = 1: harmonic cycle (our lateral default); 0.6: a smaller cycle
FIG2_DT = 1e-3  # [s] RK4 step
FIG2_T_END = 12.0  # [s]
# Starting states (y - d_y, ydot / zeta) [m]: inside and outside the cycle, two through S1 / S3
# that recover, two whose ICP lies beyond the support edge (they fall).
FIG2_STARTS = ((0.002, 0.0), (0.0, -0.004), (0.03, 0.0), (-0.024, 0.03), (0.0, 0.045),
               (0.0, -0.06), (0.0, 0.085), (-0.05, -0.035))
FIG2_WINDOW = 0.1  # [m] half width of the plotted phase plane

# Fig. 5: the paper's initial condition [x y z] = [0.1 0.1 0.2] m, |v| = 1.2 m/s; ZMP held at 0.
FIG5_COM0 = (0.1, 0.1)  # [m]
FIG5_Z0 = 0.2  # [m]
FIG5_SPEED = 1.2  # [m/s]
FIG5_DIRECTIONS = tuple(float(d) for d in range(0, 360, 30))  # [deg] from +x toward +y
FIG5_DT = 0.002  # [s]
FIG5_T_END = 0.3  # [s]

# Figs. 7-8: the parameter values of the paper's pictures (no units given in the paper).
PAPER_FIG7 = {"a": 0.1, "v_max": 1.0}
PAPER_FIG8 = {"b": 10.0, "c": 0.1, "k_p": 0.1}

# Figs. 10-11: a lateral push from the pivot toward the swing foot (the paper's experiment).
# The onset was chosen by scanning onsets over one cycle (2.0-2.84 s) at 1 N resolution: at
# 2.44 s the previous method recovers a 0.1 s push only with a small early step and falls when
# the push lasts 0.01 s longer, while the proposed one steps out and recovers both (the
# paper's Fig. 9 snapshots span 2.50-2.90 s). The magnitude is found by the scan below.
LOCI_ONSET = 2.44  # [s]
LOCI_DURATION = 0.10  # [s]
LOCI_LONGER = 0.01  # [s] "the perturbation applied 0.01 s longer" (Sec. IV)
LOCI_MAGNITUDES = tuple(float(m) for m in np.arange(18.0, 34.0, 1.0))  # [N] scanned
# [s] 800 ticks: the same compiled recorded rollout as the sweep's cycle reference (settle 2 s
# + 6 s), so the figures compile it once.
LOCI_HORIZON = 8.0
LOCI_WINDOW = (1.9, 4.6)  # [s] shown in the loci plots

# Push-recovery maps (a sweep through lipmjax.sweep).
MAP_FULL = {"impulse": {"start": 0.0, "stop": 5.0, "num": 41},
            "duration": [0.05, 0.1, 0.2, 0.3], "onset_phase": {"start": 0.0, "stop": 0.96875,
                                                               "num": 32}}
MAP_QUICK = {"impulse": [0.0, 1.5, 3.0, 4.5], "duration": [0.05, 0.1],
             "onset_phase": [0.0, 0.5]}
MAP_HORIZON = 5.0  # [s] (onsets 2.0 .. 2.9 s: at least 2 s of recovery afterwards)

# Animations.
ANIM_WINDOW = (2.2, 4.0)  # [s]
ANIM_WINDOW_QUICK = (2.4, 2.5)  # [s] quick mode: six frames, to exercise the writer
ANIM_STRIDE = 2  # ticks per frame (0.02 s)
ANIM_FPS = 25  # frames per second of the GIF: half speed at a stride of 2 ticks
RIGID_WINDOW = (2.2, 3.6)  # [s] rigid-body clip (MJX rollout, rendered by MuJoCo)
RIGID_SIZE = (300, 260)  # [px] per method (width, height)

PNG_DPI = 110


@dataclasses.dataclass
class Figure:
    """A figure with its caption (the first line is the title) and the numbers it shows."""

    name: str
    fig: Any
    caption: str
    data: dict = dataclasses.field(default_factory=dict)


def _zeta(params: Params) -> float:
    return math.sqrt(float(params.robot.g) / float(params.robot.z0))


def _with_push(params: Params, magnitude, duration, onset):

    arrays = as_arrays(params)
    dtype = jnp.asarray(arrays.dt).dtype
    push = arrays.push.replace(magnitude=jnp.asarray(magnitude, dtype),
                               duration=jnp.asarray(duration, dtype),
                               onset=jnp.asarray(onset, dtype), toward_swing=jnp.array(True))
    return arrays.replace(push=push)


def _save(figure: Figure, outdir: Path, written: list[str]) -> None:
    if figure.fig is not None:
        figure.fig.savefig(outdir / f"{figure.name}.png", dpi=PNG_DPI)
        plt.close(figure.fig)
        written.append(f"{figure.name}.png")
    (outdir / f"{figure.name}.txt").write_text(textwrap.dedent(figure.caption).strip() + "\n")
    written.append(f"{figure.name}.txt")
