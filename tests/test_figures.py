"""``lipmjax figures OUTDIR --quick`` writes every expected file, and the physics behind the
figures is right (CONTRIBUTING.md, "Tests": analytic references with named tolerances).

The CLI run is shared by the file checks (a module fixture); the physics checks call the same
data helpers with the same constants the figures use, so a wrong figure fails here.
"""

from __future__ import annotations

import math

import matplotlib.pyplot as plt
import numpy as np
import pytest

from lipmjax import figures
from lipmjax.app.cli import main as cli_main
from lipmjax.core import oscillator
from lipmjax.core.params import Params
from lipmjax.figures.oscillator import _y_range

# Relative error of the limit-cycle radius measured on the RK4 trajectory of eq. (9)
# (figures.FIG2_DT = 1 ms over figures.FIG2_T_END = 12 s) against the f(gamma*) = 0 radius.
# RK4's global error at zeta dt = 6e-3 is ~1e-9; float32 rounding of states of order 0.02 m over
# 12000 steps is ~1e-6 relative; the convergence from the starting states is complete to ~1e-7
# (the cycle attracts at rate (q+1) zeta f'(gamma*) ~ 10 1/s). Observed: < 1e-6.
CYCLE_RADIUS_RTOL = 1e-4
# Spread (max - min) of gamma over the last period, relative: a circle in gamma, not a drifting
# spiral. Same error sources as above.
CYCLE_ROUNDNESS_RTOL = 1e-4
# Relative error of the cycle period measured from zero crossings (interpolated linearly within
# a 1 ms step: the crossing time error is ~ zeta^2 dt^2 / 8 ~ 5e-6 s on a 0.84 s period).
CYCLE_PERIOD_RTOL = 1e-4
# |phi(eq. 29) - phi(eq. 28)| on the Fig. 4 grid: float32 evaluation of O(1) products.
MODE_FORM_ATOL = 1e-6
# The Figs. 10-11 push: the proposed method must step out at least this far beyond the nominal
# foot position (the paper: it "stepped out naturally"), the previous one lands within this of it
# ("rather a small step width"). Observed: 51 mm and 1.5 mm.
STEP_OUT_MIN = 0.02  # [m]
SMALL_STEP_MAX = 0.01  # [m]


@pytest.fixture(scope="module")
def quick_outdir(tmp_path_factory):
    out = tmp_path_factory.mktemp("figures_quick")
    assert cli_main(["figures", str(out), "--quick"]) == 0
    return out


@pytest.fixture(scope="module")
def params():
    return Params()


# ------------------------------------------------------------------------------ files


def test_cli_writes_every_expected_file(quick_outdir):
    written = {p.name for p in quick_outdir.iterdir()}
    missing = set(figures.expected_files(quick=True)) - written
    assert not missing, f"missing: {sorted(missing)}"
    for name in figures.expected_files(quick=True):
        path = quick_outdir / name
        assert path.stat().st_size > 0, name
        if name.endswith(".png"):
            assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
        if name.endswith(".gif"):
            assert path.read_bytes()[:6] in (b"GIF89a", b"GIF87a"), name


def test_every_figure_has_a_titled_caption(quick_outdir):
    for png in quick_outdir.glob("*.png"):
        caption = (quick_outdir / f"{png.stem}.txt").read_text()
        title, blank, *body = caption.splitlines()
        assert title and not blank and body, f"{png.stem}.txt: title, blank line, parameters"


def test_loci_caption_states_the_push_and_outcomes(quick_outdir):
    short = (quick_outdir / "fig10_11_loci.txt").read_text()
    longer = (quick_outdir / "fig10_11_loci_longer.txt").read_text()
    assert "previous: no fall" in short and "proposed: no fall" in short
    assert "previous: FELL" in longer and "proposed: no fall" in longer


# ---------------------------------------------------------------------------- physics


@pytest.mark.parametrize("rho", figures.FIG2_RHOS)
def test_fig2_cycle_radius_matches_the_analytic_one(params, rho):
    traj = figures.eq9_trajectories(params, rho, figures.FIG2_STARTS)
    o = params.oscillator
    analytic = oscillator.limit_cycle_radius(float(o.q[1]), rho, float(o.k), float(o.r))
    assert analytic > 0
    for start in (0, 2):  # from inside (0.002, 0) and from outside (0.03, 0) the cycle
        rad = figures.cycle_radius(params, rho, traj, start)
        assert rad["analytic"] == analytic
        assert rad["measured_mean"] == pytest.approx(analytic, rel=CYCLE_RADIUS_RTOL)
        assert (rad["measured_max"] - rad["measured_min"]) / analytic < CYCLE_ROUNDNESS_RTOL
    # on the cycle f = 0: harmonic with period 2 pi / (zeta sqrt(q)) for every rho
    period = figures.cycle_period(params, traj, 0)
    assert period["analytic"] == pytest.approx(
        2 * math.pi / (math.sqrt(float(params.robot.g) / float(params.robot.z0)) * math.sqrt(float(o.q[1]))))
    assert period["measured"] == pytest.approx(period["analytic"], rel=CYCLE_PERIOD_RTOL)
    # rho = 1: a harmonic oscillation of amplitude r / (q + 1) (the paper, after eq. 10)
    if rho == 1.0:
        assert analytic == pytest.approx(float(o.r) / (float(o.q[1]) + 1.0), rel=1e-12)


def test_fig2_capturability_in_saturation(params):
    """A start whose ICP lies beyond the support edge diverges (S1 / S3 of eq. 9); one inside
    returns to the cycle."""
    traj = figures.eq9_trajectories(params, 1.0, figures.FIG2_STARTS)
    lo, hi = _y_range(params)
    icp0 = np.array([s[0] + s[1] for s in figures.FIG2_STARTS])
    final = np.abs(traj["dev"][:, -1])
    beyond = (icp0 > hi) | (icp0 < lo)
    assert beyond.any() and (~beyond).any()
    assert (final[beyond] > 0.5).all()
    assert (final[~beyond] < 0.05).all()


def test_fig4_potential_equals_the_mode_form(params):
    fig = figures.fig4(params)
    assert fig.data["eq28_vs_eq29"] < MODE_FORM_ATOL
    plt.close(fig.fig)


def test_fig5_phi_strictly_decreasing_and_zero_where_the_com_turns():
    d = figures.potential_trajectories()
    assert d["pos"][:, 0] == pytest.approx(np.tile(figures.FIG5_COM0, (len(d["directions"]), 1)))
    speed0 = np.hypot(d["vel"][:, 0, 0], d["vel"][:, 0, 1])
    assert speed0 == pytest.approx(figures.FIG5_SPEED, rel=1e-6)
    assert (np.diff(d["phi"], axis=1) < 0).all(), "Phi must decrease strictly along every trajectory"
    # Phi = 0 <=> (x - x_Z) . xdot = 0 <=> the distance to the ZMP is stationary (a minimum)
    dist = np.hypot(d["pos"][..., 0], d["pos"][..., 1])
    crossed = 0
    for i in range(len(d["directions"])):
        k = np.nonzero((d["phi"][i, :-1] > 0) & (d["phi"][i, 1:] <= 0))[0]
        if len(k):
            crossed += 1
            turn = int(np.argmin(dist[i]))
            assert abs(turn - k[0]) <= 1, "Phi crosses zero at the closest approach"
        else:
            assert d["phi"][i, 0] <= 0, "no crossing only when moving away from the start"
    assert crossed >= 2


def test_fig7_signs_are_properties_1_and_2():
    e, phi = np.meshgrid(np.linspace(-20, 20, 41), np.linspace(-2, 2, 41))
    v = figures.vertical_velocity_field(e, phi, **figures.PAPER_FIG7)
    inside = (e < 0) & (phi > 0)
    assert (v[inside] > 0).all()
    assert (v[(phi < 0) | (e > 0)] < 0).all()
    np.testing.assert_allclose(v, np.tanh(np.minimum(phi, -figures.PAPER_FIG7["a"] * e)),
                               atol=1e-6)


def test_fig8_as_read_suppresses_positive_phi_and_as_printed_does_not():
    kw = figures.PAPER_FIG8
    err = np.array([-1.0])
    read_pos, read_neg = (figures.horizontal_velocity_field(err, p, **kw)[0] for p in (1.0, -1.0))
    print_pos, print_neg = (figures.horizontal_velocity_field(err, p, **kw, printed=True)[0]
                            for p in (1.0, -1.0))
    assert read_pos < read_neg  # properties 4-5: Phi > 0 suppresses, Phi < 0 magnifies
    assert print_pos > print_neg  # the printed sign does the opposite
    assert read_pos == pytest.approx(print_neg) and read_neg == pytest.approx(print_pos)
    # the limits of the gain: c k_p and k_p
    big = figures.horizontal_velocity_field(err, np.array([50.0, -50.0]), **kw)
    np.testing.assert_allclose(big, [kw["c"] * kw["k_p"], kw["k_p"]], rtol=1e-5)


def test_figs10_11_push_shows_the_papers_contrast(params):
    scan = figures.contrast_push_scan(params)
    choice = figures.choose_contrast_push(scan)
    assert choice["exact"], "no scanned magnitude shows the paper's contrast any more"
    frames = figures.loci_frames(params, choice["magnitude"], figures.LOCI_DURATION)
    nominal = float(params.robot.foot_y)
    reach = {}
    for k, df in frames.items():
        after = df[df["t"] >= figures.LOCI_ONSET]
        reach[k] = np.abs(np.r_[after["left_y"], after["right_y"]]).max() - nominal
        assert not df["fell"].any(), k
    assert reach["proposed"] > STEP_OUT_MIN
    assert reach["previous"] < SMALL_STEP_MAX
