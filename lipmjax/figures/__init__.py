"""The paper's figures, regenerated from the package's code: ``lipmjax figures OUTDIR``.

Every curve is computed by the library's pure functions (eqs. (5)-(9) from
:mod:`lipmjax.oscillator`, eq. (29)-(30) from :mod:`lipmjax.dynamics`, eqs. (31)-(35) from
:mod:`lipmjax.proposed`, the rollouts of :mod:`lipmjax.rollout`, the sweeps of
:mod:`lipmjax.sweep`); nothing is hard-coded. One module per figure group, each with three
layers:

* **data** (``eq9_trajectories``, ``potential_trajectories``, ``*_field``,
  ``contrast_push_scan``, ``loci_frames``, ``run_push_map``, ``rigid_traces``, ...): small JAX
  helpers around the library's pure functions, jitted and vmapped here because this is an entry
  point (the library itself never jits: CONTRIBUTING.md). They return NumPy arrays or DataFrames.
* **plots** (``plot_*``): matplotlib only, from arrays / DataFrames (no JAX: CONTRIBUTING.md);
  the drawing shared with other plots (loci, fall maps, field panels, the frontal panel) is in
  :mod:`lipmjax.plotting`.
* **figures** (``fig*``): data + plot + caption, each returning a :class:`Figure`;
  :func:`main` saves ``<name>.png`` and ``<name>.txt`` (title and parameters) for each.

| file | paper | what | module |
|---|---|---|---|
| ``fig2_phase_portrait`` | Fig. 2 | eq. (9) in (y - d_y, ydot / zeta), limit cycle, S1 / S3 | ``oscillator`` |
| ``fig4_potential_phase_space`` | Fig. 4 | phi of eq. (29), the mode axes of eq. (26) | ``potential`` |
| ``fig5_potential_trajectories`` | Fig. 5 | Phi of eq. (30) along LIPM trajectories | ``potential`` |
| ``fig7_vertical_velocity`` | Fig. 7 | eq. (31) over (z_F - h, Phi) | ``velocity`` |
| ``fig8_horizontal_velocity`` | Fig. 8 | eq. (32) over (x_F - d_x_F, Phi), as read and as printed | ``velocity`` |
| ``fig10_11_loci`` / ``fig10_11_loci_longer`` | Figs. 10-11 | loci under a lateral push | ``loci`` |
| ``push_maps`` / ``push_maps_onset`` | - | push-recovery maps of both methods (a sweep) | ``maps`` |
| ``push_recovery.gif`` | Fig. 9 | frontal view of the pushed point-mass rollouts | ``loci`` |
| ``rigid_body.gif`` | Fig. 9 | the same push on the MJX rigid body (needs an OpenGL context) | ``rigid`` |

The parameters of every figure are in :mod:`lipmjax.figures.common`. Everything the modules
define publicly is re-exported here (``lipmjax.figures.fig2``, ``lipmjax.figures.LOCI_ONSET``,
...).
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # before any figure module imports pyplot

from lipmjax.figures.common import (  # noqa: E402
    ANIM_FPS,
    ANIM_STRIDE,
    ANIM_WINDOW,
    ANIM_WINDOW_QUICK,
    FIG2_DT,
    FIG2_RHOS,
    FIG2_STARTS,
    FIG2_T_END,
    FIG2_WINDOW,
    FIG5_COM0,
    FIG5_DIRECTIONS,
    FIG5_DT,
    FIG5_SPEED,
    FIG5_T_END,
    FIG5_Z0,
    LOCI_DURATION,
    LOCI_HORIZON,
    LOCI_LONGER,
    LOCI_MAGNITUDES,
    LOCI_ONSET,
    LOCI_WINDOW,
    MAP_FULL,
    MAP_HORIZON,
    MAP_QUICK,
    PAPER_FIG7,
    PAPER_FIG8,
    PNG_DPI,
    RIGID_SIZE,
    RIGID_WINDOW,
    Figure,
    _save,
)
from lipmjax.figures.loci import (  # noqa: E402
    choose_contrast_push,
    contrast_push_scan,
    figs10_11,
    landing_targets,
    loci_frames,
    push_recovery_animation,
    write_animation,
)
from lipmjax.figures.maps import push_map_config, push_maps, run_push_map  # noqa: E402
from lipmjax.figures.oscillator import (  # noqa: E402
    cycle_period,
    cycle_radius,
    eq9_desired_zmp,
    eq9_trajectories,
    fig2,
    plot_phase_portrait,
)
from lipmjax.figures.potential import (  # noqa: E402
    fig4,
    fig5,
    lipm_flow,
    lipm_modes,
    plot_potential_phase_space,
    plot_potential_trajectories,
    potential_grid,
    potential_trajectories,
)
from lipmjax.figures.rigid import (  # noqa: E402
    RIGID_RENDER_SCRIPT,
    gl_backend,
    render_rigid_gif,
    rigid_animation,
    rigid_traces,
)
from lipmjax.figures.velocity import (  # noqa: E402
    air_segment,
    fig7,
    fig8,
    horizontal_velocity_field,
    plot_horizontal_fields,
    plot_vertical_fields,
    swing_paths,
    vertical_velocity_field,
)
from lipmjax.params import Params  # noqa: E402

__all__ = [
    # entry points
    "main", "expected_files", "Figure",
    # parameters (common)
    "ANIM_FPS", "ANIM_STRIDE", "ANIM_WINDOW", "ANIM_WINDOW_QUICK", "FIG2_DT", "FIG2_RHOS",
    "FIG2_STARTS", "FIG2_T_END", "FIG2_WINDOW", "FIG5_COM0", "FIG5_DIRECTIONS", "FIG5_DT",
    "FIG5_SPEED", "FIG5_T_END", "FIG5_Z0", "LOCI_DURATION", "LOCI_HORIZON", "LOCI_LONGER",
    "LOCI_MAGNITUDES", "LOCI_ONSET", "LOCI_WINDOW", "MAP_FULL", "MAP_HORIZON", "MAP_QUICK",
    "PAPER_FIG7", "PAPER_FIG8", "PNG_DPI", "RIGID_SIZE", "RIGID_WINDOW",
    # Fig. 2 (oscillator)
    "eq9_trajectories", "eq9_desired_zmp", "cycle_radius", "cycle_period",
    "plot_phase_portrait", "fig2",
    # Figs. 4-5 (potential)
    "lipm_modes", "potential_grid", "lipm_flow", "potential_trajectories",
    "plot_potential_phase_space", "plot_potential_trajectories", "fig4", "fig5",
    # Figs. 7-8 (velocity)
    "vertical_velocity_field", "horizontal_velocity_field", "swing_paths", "air_segment",
    "plot_vertical_fields", "plot_horizontal_fields", "fig7", "fig8",
    # Figs. 10-11 and the animation (loci)
    "contrast_push_scan", "choose_contrast_push", "loci_frames", "landing_targets",
    "write_animation", "figs10_11", "push_recovery_animation",
    # push-recovery maps (maps)
    "push_map_config", "run_push_map", "push_maps",
    # rigid body (rigid)
    "RIGID_RENDER_SCRIPT", "gl_backend", "rigid_traces", "render_rigid_gif", "rigid_animation",
]


def expected_files(quick: bool) -> list[str]:
    """What :func:`main` always writes (``rigid_body.*`` only where it can render)."""
    names = ["fig2_phase_portrait", "fig4_potential_phase_space", "fig5_potential_trajectories",
             "fig7_vertical_velocity", "fig8_horizontal_velocity", "fig10_11_loci",
             "fig10_11_loci_longer", "push_maps", "push_maps_onset"]
    files = [f"{n}.{e}" for n in names for e in ("png", "txt")]
    files += ["push_recovery.gif", "push_recovery.txt"]
    return files


def main(outdir: str, quick: bool = False) -> int:
    """Regenerate every figure into ``outdir``; ``quick``: a tiny push-map sweep and no
    rigid-body rendering (for tests). Returns the exit code."""
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    params = Params()
    written: list[str] = []
    t_start = time.perf_counter()

    def log(msg):
        print(f"[figures {time.perf_counter() - t_start:6.1f} s] {msg}", flush=True)

    for build in (lambda: fig2(params), lambda: fig4(params), fig5):
        f = build()
        _save(f, out, written)
        log(f"wrote {f.name}")

    scan = contrast_push_scan(params)
    choice = choose_contrast_push(scan)
    loci, frames = figs10_11(params, scan, choice)
    mag = choice["magnitude"]
    for f in loci:
        _save(f, out, written)
        log(f"wrote {f.name}")
    log(f"Figs. 10-11 push: {mag:g} N at {LOCI_ONSET:g} s for {LOCI_DURATION:g} / "
        f"{LOCI_DURATION + LOCI_LONGER:g} s (paper's contrast found: {choice['exact']})")

    h, dt = float(params.proposed.h), float(params.dt)
    unpushed = loci_frames(params, 0.0, 0.0, LOCI_ONSET)["proposed"]
    _save(fig7(params, air_segment(swing_paths(unpushed, h), 3.0, dt=dt)), out, written)
    log("wrote fig7_vertical_velocity")
    pushed = swing_paths(frames[LOCI_DURATION]["proposed"], h)
    _save(fig8(params, air_segment(pushed, LOCI_ONSET, whole=False, dt=dt)), out, written)
    log("wrote fig8_horizontal_velocity")

    with tempfile.TemporaryDirectory() as tmp:
        maps, _ = push_maps(params, quick, Path(tmp))
    for f in maps:
        _save(f, out, written)
        log(f"wrote {f.name}")

    info = push_recovery_animation(params, frames[LOCI_DURATION + LOCI_LONGER], mag, out,
                                   quick)
    written += ["push_recovery.gif", "push_recovery.txt"]
    log(f"wrote push_recovery.gif ({info['bytes'] / 1024:.0f} KB)")

    if quick:
        log("rigid_body.gif: skipped in quick mode (MJX compilation takes minutes on a CPU)")
    else:
        f = rigid_animation(params, mag, LOCI_DURATION + LOCI_LONGER, out, log)
        if f is not None:
            _save(f, out, written)
            written.append("rigid_body.gif")
            log("wrote rigid_body.gif")
    log(f"done: {len(written)} files in {out}")
    return 0
