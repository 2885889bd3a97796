"""The optional plant terms of the point mass (lipmjax/core/plant.py, ``params.plant``;
docs/model.md "Plant terms"): off they leave the paper's model as it was, on they follow their
closed forms, and bad values are refused naming the field."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from lipmjax.backends.point_mass import rollout
from lipmjax.core import plant, support
from lipmjax.core.params import (
    ParameterError,
    Params,
    as_arrays,
    leaf_names,
    set_by_name,
    validate,
)
from lipmjax.core.vec import Vec2
from lipmjax.methods import Method

# the 5 s horizon of the CLI's short rollouts
N_TICKS = 500
# [m] float32 rounding of COM positions of order 0.1 m over a few hundred ticks of the same
# arithmetic in a different program (fusion and operation order differ)
COM_EPS = 1e-5
# [-] float64 rounding of the lag's recursion over 50 ticks
LAG_EPS = 1e-12
PLANT = ("plant.obs_tau", "plant.track_omega", "plant.zmp_tau", "plant.push_height",
         "plant.swing_mass", "plant.swing_tau")


def _pushed(**plant_terms) -> Params:
    p = set_by_name(Params(), "push.toward_swing", True)
    for name, value in {"push.onset": 2.3, "push.duration": 0.1, "push.magnitude": 15.0}.items():
        p = set_by_name(p, name, value)
    for name, value in plant_terms.items():
        p = set_by_name(p, f"plant.{name}", value)
    return p


_ROLLOUT = jax.jit(lambda p: rollout(p, Method.PROPOSED, N_TICKS)[:2])


def test_the_section_is_optional_and_its_leaves_are_parameters():
    assert Params().plant is None
    assert set(PLANT) <= set(leaf_names())
    p = set_by_name(Params(), "plant.zmp_tau", 0.03)
    assert float(p.plant.zmp_tau) == 0.03
    assert float(p.plant.obs_tau) == 0.0 and float(p.plant.push_height) == 0.0


@pytest.mark.parametrize("name,value,allowed", [
    ("plant.zmp_tau", -0.01, "in [0, 10]"),
    ("plant.obs_tau", 11.0, "in [0, 10]"),
    ("plant.track_omega", -1.0, "in [0, 1000]"),
    ("plant.push_height", 2.0, "in [0, 1]"),
    ("plant.swing_mass", 0.6, "in [0, 0.5]"),
    ("plant.swing_mass", -0.1, "in [0, 0.5]"),
    ("plant.swing_tau", -0.01, "in [0, 10]"),
])
def test_out_of_range_values_are_refused_naming_field_value_and_range(name, value, allowed):
    with pytest.raises(ParameterError) as err:
        validate(set_by_name(Params(), name, value))
    assert str(err.value) == f"parameter '{name}' = {value:g}: must be {allowed}"


def test_terms_at_zero_are_the_paper_model():
    """The section with every term at 0 gives the default rollout: the same label, steps and
    criterion, and the same final COM up to float32 rounding of a different program."""
    ref_state, ref = _ROLLOUT(as_arrays(_pushed()))
    state, out = _ROLLOUT(as_arrays(_pushed(obs_tau=0.0, zmp_tau=0.0, push_height=0.0)))
    assert state.plant is not None and ref_state.plant is None
    assert bool(out.fell) == bool(ref.fell) and int(out.steps) == int(ref.steps)
    assert int(out.criterion) == int(ref.criterion)
    np.testing.assert_allclose(state.com_pos.array(), ref_state.com_pos.array(), atol=COM_EPS)


def test_unpushed_observer_sees_the_true_state():
    """Without a push the observer's model is the plant: its prediction stays on the true
    state, so the unpushed gait is the paper's (up to float rounding)."""
    base = set_by_name(Params(), "push.magnitude", 0.0)
    ref_state, ref = _ROLLOUT(as_arrays(base))
    state, out = _ROLLOUT(as_arrays(set_by_name(base, "plant.obs_tau", 0.2)))
    assert int(out.steps) == int(ref.steps) and not bool(out.fell)
    np.testing.assert_allclose(state.com_pos.array(), ref_state.com_pos.array(), atol=COM_EPS)
    np.testing.assert_allclose(state.plant.pred_pos.array(), state.com_pos.array(), atol=COM_EPS)


def test_observer_lag_weakens_and_tracking_restores():
    """A 15 N x 0.1 s push that the paper's model recovers: seen through a 0.2 s observer alone
    the error grows with the LIPM's divergent mode (exp(zeta dt) (1 - dt / tau) > 1 per tick)
    and the point mass falls; with the servos tracking the observer's model it recovers."""
    assert not bool(_ROLLOUT(as_arrays(_pushed()))[1].fell)
    assert bool(_ROLLOUT(as_arrays(_pushed(obs_tau=0.2)))[1].fell)
    assert not bool(_ROLLOUT(as_arrays(_pushed(obs_tau=0.2, track_omega=30.0)))[1].fell)


def test_push_height_is_a_scaled_force():
    """A push h above the COM moves the COM as the force times 1 + h / z0 at the COM."""
    h = 0.096
    scale = 1.0 + h / float(Params().robot.z0)
    lever_state, lever = _ROLLOUT(as_arrays(_pushed(push_height=h)))
    scaled = set_by_name(_pushed(), "push.magnitude", 15.0 * scale)
    scaled = set_by_name(scaled, "plant.obs_tau", 0.0)  # the same program, terms off
    ref_state, ref = _ROLLOUT(as_arrays(scaled))
    assert bool(lever.fell) == bool(ref.fell) and int(lever.steps) == int(ref.steps)
    np.testing.assert_allclose(lever_state.com_pos.array(), ref_state.com_pos.array(),
                               atol=COM_EPS)


def test_zmp_lag_step_response_is_the_closed_form(x64):
    """A step of the commanded ZMP inside the support region is realised after k ticks as
    1 - exp(-(k + 1) dt / tau) of the step (the exact first-order lag, sampled at tick ends)."""
    tau, dt, n = 0.03, 0.01, 50
    terms = set_by_name(Params(), "plant.zmp_tau", tau).plant
    terms = as_arrays(Params().replace(plant=terms)).plant
    one = jnp.float64(1.0)
    region = support.support_region(Vec2(one * 0.0, one * 0.1), Vec2(one * 0.0, one * -0.1),
                                    jnp.bool_(True), Vec2(one * 0.05, one * 0.04))
    zero = Vec2(one * 0.0, one * 0.0)
    cmd = Vec2(one * 0.02, one * 0.05)
    z = zero
    for k in range(n):
        z = plant.realised_zmp(terms, dt, z, cmd, region, zero, zero, 1.0)
        frac = 1.0 - math.exp(-(k + 1) * dt / tau)
        assert abs(float(z.x) - 0.02 * frac) < LAG_EPS and abs(float(z.y) - 0.05 * frac) < LAG_EPS


def test_realised_zmp_stays_in_the_support_region(x64):
    """Tracking may ask for a ZMP beyond the sole: the plant realises the nearest point of S."""
    terms = as_arrays(set_by_name(Params(), "plant.track_omega", 30.0)).plant
    one = jnp.float64(1.0)
    centre = Vec2(one * 0.0, one * 0.0)
    region = support.support_region(centre, centre, jnp.bool_(False), Vec2(one * 0.05, one * 0.04))
    z = plant.realised_zmp(terms, 0.01, centre, centre, region, Vec2(one * 0.0, one * 0.1),
                           Vec2(one * 0.0, one * 0.0), math.sqrt(9.8 / 0.26))
    assert float(z.y) == pytest.approx(0.04) and float(z.x) == 0.0


def _region(one):
    """One sole at the origin, half sizes 0.05 x 0.04 m."""
    centre = Vec2(one * 0.0, one * 0.0)
    return support.support_region(centre, centre, jnp.bool_(False), Vec2(one * 0.05, one * 0.04))


def test_swing_shift_is_the_lagged_acceleration_times_the_mass(x64):
    """The leg's acceleration follows the sole's commanded one through the exact first-order
    lag, keeps its integral (the momentum the leg exchanges), and costs the ZMP mu a / zeta^2."""
    tau, dt, mu, zeta = 0.02, 0.01, 0.1, math.sqrt(9.8 / 0.26)
    p = set_by_name(set_by_name(Params(), "plant.swing_mass", mu), "plant.swing_tau", tau)
    terms = as_arrays(p).plant
    one = jnp.float64(1.0)
    rest, moving = Vec2(one * 0.0, one * 0.0), Vec2(one * 0.0, one * 0.5)
    acc, total = rest, 0.0
    for k in range(200):  # the sole jumps to 0.5 m/s in the first tick, then holds it
        acc, shift = plant.swing_shift(terms, dt, acc, rest if k == 0 else moving, moving, zeta)
        commanded = 0.5 / dt  # the first tick's commanded acceleration
        assert float(acc.y) == pytest.approx(commanded * math.exp(-k * dt / tau)
                                             * (1.0 - math.exp(-dt / tau)), rel=1e-12)
        assert float(shift.y) == pytest.approx(mu * float(acc.y) / zeta**2, rel=1e-12)
        assert float(acc.x) == 0.0
        total += float(acc.y) * dt
    assert total == pytest.approx(0.5, rel=1e-9)  # the velocity change, kept by the lag


def test_swing_leg_costs_only_what_the_sole_cannot_give(x64):
    """Inside the support region the servos pay for the swing leg: the COM's ZMP is the
    commanded one. At the region's edge the ground gives the edge and the COM's ZMP is the
    edge less the leg's shift: the COM feels mu a where the sole cannot pay."""
    terms = as_arrays(set_by_name(Params(), "plant.swing_mass", 0.1)).plant
    one = jnp.float64(1.0)
    region, zero = _region(one), Vec2(one * 0.0, one * 0.0)
    zeta = math.sqrt(9.8 / 0.26)
    cmd = Vec2(one * 0.01, one * 0.02)
    small = Vec2(one * 0.0, one * 0.01)  # 0.03 m with the command: inside the sole
    z = plant.realised_zmp(terms, 0.01, cmd, cmd, region, zero, zero, zeta, small)
    assert float(z.x) == pytest.approx(0.01) and float(z.y) == pytest.approx(0.02)
    large = Vec2(one * 0.0, one * 0.05)  # 0.07 m: beyond the sole's edge at 0.04 m
    z = plant.realised_zmp(terms, 0.01, cmd, cmd, region, zero, zero, zeta, large)
    assert float(z.x) == pytest.approx(0.01) and float(z.y) == pytest.approx(0.04 - 0.05)
    # the term off: the shift of a sole with no mass is 0, and the command is returned as it is
    off = as_arrays(set_by_name(Params(), "plant.swing_tau", 0.02)).plant
    acc, shift = plant.swing_shift(off, 0.01, zero, zero, Vec2(one * 0.0, one * 1.0), zeta)
    assert float(shift.y) == 0.0 and float(acc.y) > 0.0
    z = plant.realised_zmp(off, 0.01, cmd, cmd, region, zero, zero, zeta, shift)
    assert float(z.x) == 0.01 and float(z.y) == 0.02


def test_swing_leg_reaction_weakens_the_point_mass():
    """A heavy swing leg costs the point mass robustness wherever its ZMP is saturated: with
    the leg's reaction on (mu = 0.2, lag 0.02 s) a 25 N x 0.1 s push drives the ICP further
    outside the support region, and a 35 N one that the paper's model recovers fells it; the
    unpushed gait stays a gait."""
    base = set_by_name(Params(), "push.magnitude", 0.0)
    _, out = _ROLLOUT(as_arrays(set_by_name(base, "plant.swing_mass", 0.2)))
    assert not bool(out.fell) and int(out.steps) >= 4

    def pushed(magnitude, **terms):
        return _ROLLOUT(as_arrays(set_by_name(_pushed(**terms), "push.magnitude", magnitude)))[1]

    light, heavy = pushed(25.0, obs_tau=0.0), pushed(25.0, swing_mass=0.2, swing_tau=0.02)
    assert not bool(light.fell) and not bool(heavy.fell)
    assert float(heavy.peak_icp_out) > float(light.peak_icp_out) + 0.01
    assert not bool(pushed(35.0, obs_tau=0.0).fell)
    assert bool(pushed(35.0, swing_mass=0.2, swing_tau=0.02).fell)


def test_tracking_gains_place_a_double_pole():
    """s^2 + zeta^2 c_d s + zeta^2 (c_p - 1) = (s + omega)^2."""
    zeta, omega = math.sqrt(9.8 / 0.26), 30.0
    c_p, c_d = plant.tracking_gains(omega, zeta)
    assert zeta**2 * c_d == pytest.approx(2 * omega)
    assert zeta**2 * (c_p - 1.0) == pytest.approx(omega**2)


def test_observe_is_the_first_order_pull(x64):
    """One tick of the observer: pred + (1 - exp(-dt / tau)) (true - pred)."""
    tau, dt = 0.2, 0.01
    terms = as_arrays(set_by_name(Params(), "plant.obs_tau", tau)).plant
    one = jnp.float64(1.0)
    state = plant.init(Vec2(one * 0.0, one * 0.0), Vec2(one * 0.1, one * 0.0))
    pos, vel = plant.observe(terms, dt, state, Vec2(one * 0.01, one * 0.02),
                             Vec2(one * 0.3, one * -0.1))
    k = 1.0 - math.exp(-dt / tau)
    assert float(pos.x) == pytest.approx(0.01 * k, rel=1e-12)
    assert float(vel.x) == pytest.approx(0.1 + (0.3 - 0.1) * k, rel=1e-12)
    assert float(vel.y) == pytest.approx(-0.1 * k, rel=1e-12)


def test_rigid_push_at_the_com_adds_the_lever_torque():
    """``MjxParams.push_at_com``: a push toward +y applied 0.1 m below the torso's COM (at the
    whole-body COM) gives the torso the torque (0.1 F, 0, 0) about its own COM, which tips its
    top toward -y, against the tip of the same force at the torso's COM."""
    from lipmjax.backends.mjx.physics import _lever_torque

    torque = _lever_torque(np.array([0.0, 0.0, 0.26]), np.array([0.0, 0.0, 0.36]),
                           np.array([0.0, 20.0]), np)
    np.testing.assert_allclose(torque, [2.0, 0.0, 0.0], atol=1e-12)


def _calibration_script():
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "docs/scripts/calibrate_point_mass.py"
    spec = importlib.util.spec_from_file_location("calibrate_point_mass", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_neighbour_reference_interpolates_the_robots_own_labels():
    """The calibration's reference (docs/scripts/calibrate_point_mass.py): a boundary that does
    not move with the onset phase is interpolated exactly on the phase split; one that moves by
    an impulse step every phase gives ties on the boundary rows (half a point each) and right
    labels elsewhere."""
    cal = _calibration_script()
    frame, step = _boundary_frame()
    held = cal.split_mask(frame, "phase", 0)
    assert held.sum() == len(frame) // 2
    flat = frame.assign(fell=frame["impulse"] > 2.0)
    assert cal.neighbour_reference(flat, held)["held_out"] == 1.0
    # the threshold one impulse step higher at every odd phase: both neighbours (even phases)
    # agree with each other and miss the odd phase's boundary row
    moving = frame.assign(fell=frame["impulse"] > 2.0 + step * (frame["pi"] % 2) + 1e-9)
    ref = cal.neighbour_reference(moving, held)
    assert ref["held_out"] == pytest.approx(15 / 16)
    assert ref["held_out_ties"] == 0.0


def _boundary_frame(n_phase=8):
    import pandas as pd

    imp, ph = np.linspace(0.0, 3.75, 16), np.arange(n_phase) / n_phase
    rows = [dict(method=m, **{"landing.target": "icp"}, impulse=i, duration=0.1,
                 onset_phase=p, pi=k) for m in ("previous", "proposed")
            for k, p in enumerate(ph) for i in imp]
    return pd.DataFrame(rows), imp[1] - imp[0]


def test_flat_reference_fits_one_threshold_per_method_rule_and_duration():
    """The lookup-table reference: a boundary that does not move with the onset phase is
    predicted exactly, at its own impulse for each method; one that is a step higher at every
    odd phase (the held-out ones) is missed on one row of 16 there."""
    cal = _calibration_script()
    frame, step = _boundary_frame()
    held = cal.split_mask(frame, "phase", 0)
    level = np.where(frame["method"] == "previous", 2.0, 2.6)
    flat = frame.assign(fell=frame["impulse"] > level)
    ref = cal.flat_reference(flat, held)
    assert ref["held_out"] == 1.0 and ref["train"] == 1.0
    assert ref["thresholds"]["previous / icp / 0.1"] == pytest.approx(2.125)
    assert ref["thresholds"]["proposed / icp / 0.1"] == pytest.approx(2.625)
    moving = frame.assign(fell=frame["impulse"] > level + step * (frame["pi"] % 2) + 1e-9)
    ref = cal.flat_reference(moving, held)
    assert ref["train"] == 1.0
    assert ref["held_out"] == pytest.approx(15 / 16)
    assert ref["held_out_ceiling"] == 1.0  # the held-out boundary, chosen on itself, is flat
    assert ref["held_out_by_group"] == {"previous / icp": pytest.approx(15 / 16),
                                        "proposed / icp": pytest.approx(15 / 16)}


def test_phase_information_measures_whether_the_point_mass_follows_the_robot_over_phase():
    """Correlation 1 and no level error for a point mass that reproduces the robot's boundary
    moving over the phase; -1 for one moving the opposite way, a step higher on average;
    none for a point mass whose boundary does not move at all."""
    cal = _calibration_script()
    frame, step = _boundary_frame()
    keys = cal.KEYS
    wave = step * (frame["pi"] % 2)
    rigid = frame.assign(fell=frame["impulse"] > 2.0 + wave + 1e-9)
    info = cal.phase_information(rigid, rigid[keys + ["fell"]])
    assert info["mean_correlation"] == pytest.approx(1.0)
    assert info["mean_abs_level_error"] == 0.0
    assert info["mean_rigid_std"] == pytest.approx(0.5)
    against = frame.assign(fell=frame["impulse"] > 2.0 + 2 * step - wave + 1e-9)
    info = cal.phase_information(rigid, against[keys + ["fell"]])
    assert info["mean_correlation"] == pytest.approx(-1.0)
    assert info["mean_abs_level_error"] == pytest.approx(1.0)
    still = frame.assign(fell=frame["impulse"] > 2.0)
    info = cal.phase_information(rigid, still[keys + ["fell"]])
    assert info["mean_correlation"] is None and info["mean_pm_std"] == 0.0


def test_phase_smoothing_votes_over_neighbouring_onsets():
    """A point mass that falls at one isolated onset phase below the robot's boundary: the
    majority over three onsets removes that dip; the robot's own curve, a step higher at
    every odd phase, correlates with itself shifted by one phase at -1."""
    cal = _calibration_script()
    frame, step = _boundary_frame()
    held = cal.split_mask(frame, "phase", 0)  # the dip's phase (3) is held out
    rigid = frame.assign(fell=frame["impulse"] > 2.0)
    dip = frame.assign(fell=(frame["impulse"] > 2.0) | ((frame["pi"] == 3) & (frame["impulse"] > 1.0)))
    keys = cal.KEYS
    raw = (dip["fell"] == rigid["fell"]).mean()
    assert raw < 1.0
    assert cal.phase_smoothed(rigid, dip[keys + ["fell"]], held, widths=(1,)) == {"3": 1.0}
    # over every onset: the phase-averaged map at 50 %, a tie (4 of 8) falling
    assert cal.phase_smoothed(rigid, dip[keys + ["fell"]], held, widths=(4,)) == {"all": 1.0}
    half = frame.assign(fell=(frame["impulse"] > 2.0) | ((frame["pi"] < 4) & (frame["impulse"] > 1.0)))
    smooth = cal.smooth_labels(half[keys + ["fell"]], 16)
    np.testing.assert_array_equal(smooth["fell"], frame["impulse"] > 1.0)
    moving = frame.assign(fell=frame["impulse"] > 2.0 + step * (frame["pi"] % 2) + 1e-9)
    auto = cal.phase_information(moving, rigid[keys + ["fell"]])["rigid_autocorrelation"]
    assert auto["1"] == pytest.approx(-1.0) and auto["2"] == pytest.approx(1.0)


def test_calibrated_setting_is_a_params_file_for_the_sweep(tmp_path):
    """--params-out writes the calibrated setting so that `lipmjax sweep --params` reads it
    back exactly, and the sweep's config takes it (a point-mass backend with its plant)."""
    from lipmjax.scenarios.config import load_config, read_params_file

    cal = _calibration_script()
    setting = {"plant.obs_tau": 0.4863, "plant.swing_mass": 0.08891, "reach.width_max": 0.1003}
    path = tmp_path / "calibrated.toml"
    cal.write_params(path, setting, "a test")
    assert read_params_file(path) == setting
    cfg = load_config(cal.CONFIG, {"sweep.backend": "point_mass"}, params_file=path)
    params = cfg.base_params()
    assert float(params.plant.obs_tau) == pytest.approx(0.4863)
    assert float(params.reach.width_max) == pytest.approx(0.1003)


def test_stand_in_agreement_reads_the_point_mass_cell_at_fifty_percent():
    """docs/scripts/stand_in_boundaries.py: a point-mass cell that falls in half of its onsets
    or more predicts a fall at every onset; the share is counted on all pushes and on the odd
    (held-out) onsets."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "docs/scripts/stand_in_boundaries.py"
    spec = importlib.util.spec_from_file_location("stand_in_boundaries", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    frame, _ = _boundary_frame(4)
    rigid = frame.assign(fell=frame["impulse"] > 2.0)
    # the point mass falls from 2.25 N s at phases 0 and 1 and from 1.75 at phases 2 and 3:
    # its cells at 1.75 and 2.0 N s fall at half of their onsets, so the stand-in says falls
    # there at every onset, where the robot stands: 2 of 16 wrong
    pm = frame.assign(fell=frame["impulse"] > np.where(frame["pi"] < 2, 2.0, 1.5))
    table = mod.stand_in_agreement(rigid, mod.cell_fall_shares(pm))
    assert list(table["all"]) == [pytest.approx(14 / 16)] * 2
    assert list(table["held_out"]) == [pytest.approx(14 / 16)] * 2
    # a point mass a step weaker at one onset only (a quarter of the cell): no change at all
    one = frame.assign(fell=frame["impulse"] > np.where(frame["pi"] == 3, 1.75, 2.0))
    assert list(mod.stand_in_agreement(rigid, mod.cell_fall_shares(one))["all"]) == [1.0] * 2
