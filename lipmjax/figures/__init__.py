"""The paper's figures, regenerated from the package's code: ``lipmjax figures OUTDIR``.

Every curve is computed by the library's pure functions (eqs. (5)-(9) from
:mod:`lipmjax.core.oscillator`, eq. (29)-(30) from :mod:`lipmjax.core.dynamics`, eqs. (31)-(35) from
:mod:`lipmjax.methods.proposed`, the rollouts of :mod:`lipmjax.backends.point_mass`, the sweeps of
:mod:`lipmjax.sweep`); nothing is hard-coded. One module per figure group, each with three
layers:

* **data** (``eq9_trajectories``, ``potential_trajectories``, ``*_field``,
  ``contrast_push_scan``, ``loci_frames``, ``run_push_map``, ``rigid_traces``, ...): small JAX
  helpers around the library's pure functions, jitted and vmapped here because this is an entry
  point (the library itself never jits: CONTRIBUTING.md). They return NumPy arrays or DataFrames.
* **plots** (``plot_*``): matplotlib only, from arrays / DataFrames (no JAX: CONTRIBUTING.md);
  the drawing shared with other plots (loci, fall maps, field panels, the frontal panel) is in
  :mod:`lipmjax.viz.plotting`.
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

from lipmjax.core.params import Params  # noqa: E402
from lipmjax.figures.common import (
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
)  # noqa: E402
from lipmjax.figures.loci import (
    choose_contrast_push,
    contrast_push_scan,
    figs10_11,
    landing_targets,
    loci_frames,
    push_recovery_animation,
    write_animation,
)  # noqa: E402
from lipmjax.figures.maps import push_map_config, push_maps, run_push_map  # noqa: E402
from lipmjax.figures.oscillator import (
    cycle_period,
    cycle_radius,
    eq9_desired_zmp,
    eq9_trajectories,
    fig2,
    plot_phase_portrait,
)  # noqa: E402
from lipmjax.figures.potential import (
    fig4,
    fig5,
    lipm_flow,
    lipm_modes,
    plot_potential_phase_space,
    plot_potential_trajectories,
    potential_grid,
    potential_trajectories,
)  # noqa: E402
from lipmjax.figures.rigid import (
    gl_backend,
    rigid_animation,
    rigid_traces,
    tile_gif,
)  # noqa: E402
from lipmjax.figures.velocity import (
    air_segment,
    fig7,
    fig8,
    horizontal_velocity_field,
    plot_horizontal_fields,
    plot_vertical_fields,
    swing_paths,
    vertical_velocity_field,
)  # noqa: E402

__all__ = [
    # entry points
    "main", "expected_files", "Figure", "FIGURES",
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
    "gl_backend", "rigid_traces", "tile_gif", "rigid_animation",
]


def expected_files(quick: bool) -> list[str]:
    """What :func:`main` always writes (``rigid_body.*`` only where it can render)."""
    names = ["fig2_phase_portrait", "fig4_potential_phase_space", "fig5_potential_trajectories",
             "fig7_vertical_velocity", "fig8_horizontal_velocity", "fig10_11_loci",
             "fig10_11_loci_longer", "push_maps", "push_maps_onset"]
    files = [f"{n}.{e}" for n in names for e in ("png", "txt")]
    files += ["push_recovery.gif", "push_recovery.txt"]
    return files


# The figure groups :func:`main` writes, in order (``lipmjax figures --only NAME,...``).
FIGURES = ("fig2", "fig4", "fig5", "fig10_11", "fig7", "fig8", "push_maps", "push_recovery",
           "rigid_body")


def main(outdir: str, quick: bool = False, only: tuple[str, ...] | None = None) -> int:
    """Regenerate the figures of :data:`FIGURES` (or those named in ``only``) into ``outdir``;
    ``quick``: a tiny push-map sweep and no rigid-body rendering (for tests).

    A figure that fails is reported in one line (``NAME: FAILED - reason``) and the others
    still run; the exit code is 1 if any failed, or if a figure named in ``only`` was skipped
    (the rigid-body GIF where no OpenGL context exists, or in quick mode), else 0."""
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    params = Params()
    written: list[str] = []
    failed: list[str] = []
    skipped: list[str] = []
    wanted = tuple(only) if only else FIGURES
    t_start = time.perf_counter()

    def log(msg):
        print(f"[figures {time.perf_counter() - t_start:6.1f} s] {msg}", flush=True)

    def attempt(name, build):
        """Run ``build`` if ``name`` is wanted; a failure is one line, not a traceback."""
        if name not in wanted:
            return
        try:
            build()
        except Exception as err:  # noqa: BLE001 - any failure of one figure: report, go on
            reason = (str(err).strip().splitlines() or [""])[0][:300]
            log(f"{name}: FAILED - {type(err).__name__}: {reason}")
            failed.append(name)

    def save(f):
        _save(f, out, written)
        log(f"wrote {f.name}")

    shared: dict = {}

    def loci():
        """The contrast-push scan and the Figs. 10-11 rollouts (Figs. 8 and the GIFs use them)."""
        if not shared:
            scan = contrast_push_scan(params)
            choice = choose_contrast_push(scan)
            shared["figs"], shared["frames"] = figs10_11(params, scan, choice)
            shared["choice"] = choice
            log(f"Figs. 10-11 push: {choice['magnitude']:g} N at {LOCI_ONSET:g} s for "
                f"{LOCI_DURATION:g} / {LOCI_DURATION + LOCI_LONGER:g} s (paper's contrast "
                f"found: {choice['exact']})")
        return shared

    attempt("fig2", lambda: save(fig2(params)))
    attempt("fig4", lambda: save(fig4(params)))
    attempt("fig5", lambda: save(fig5()))
    attempt("fig10_11", lambda: [save(f) for f in loci()["figs"]])
    h, dt = float(params.proposed.h), float(params.dt)

    def build_fig7():
        unpushed = loci_frames(params, 0.0, 0.0, LOCI_ONSET)["proposed"]
        save(fig7(params, air_segment(swing_paths(unpushed, h), 3.0, dt=dt)))

    def build_fig8():
        pushed = swing_paths(loci()["frames"][LOCI_DURATION]["proposed"], h)
        save(fig8(params, air_segment(pushed, LOCI_ONSET, whole=False, dt=dt)))

    attempt("fig7", build_fig7)
    attempt("fig8", build_fig8)

    def build_maps():
        with tempfile.TemporaryDirectory() as tmp:
            maps, _ = push_maps(params, quick, Path(tmp))
        for f in maps:
            save(f)

    attempt("push_maps", build_maps)

    def build_animation():
        info = push_recovery_animation(params, loci()["frames"][LOCI_DURATION + LOCI_LONGER],
                                       loci()["choice"]["magnitude"], out, quick)
        written.extend(["push_recovery.gif", "push_recovery.txt"])
        log(f"wrote push_recovery.gif ({info['bytes'] / 1024:.0f} KB)")

    attempt("push_recovery", build_animation)

    def build_rigid():
        if quick:
            log("rigid_body.gif: skipped in quick mode (MJX compilation takes minutes on a CPU)")
            skipped.append("rigid_body")
            return
        f = rigid_animation(params, loci()["choice"]["magnitude"], LOCI_DURATION + LOCI_LONGER,
                            out, log)
        if f is None:  # no OpenGL context: the reason is logged
            skipped.append("rigid_body")
            return
        _save(f, out, written)
        written.append("rigid_body.gif")
        log("wrote rigid_body.gif")

    attempt("rigid_body", build_rigid)
    requested_skips = [n for n in skipped if only and n in only]
    log(f"done: {len(written)} files in {out}"
        + (f"; FAILED: {', '.join(failed)}" if failed else "")
        + (f"; skipped although requested: {', '.join(requested_skips)}"
           if requested_skips else ""))
    return 1 if failed or requested_skips else 0
