"""The ideal-controller limit (lipmjax/core/limit.py) against closed forms, an independent
simulation of its own schedules, a larger search, and the rollouts it must bound."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pandas as pd
import pytest

from lipmjax.core import capture, limit
from lipmjax.core.params import Params, set_by_name
from lipmjax.core.vec import Vec2

# [N s] the closed forms are limits of an instantaneous push; the test's push lasts IMPULSIVE
# seconds, over which the ICP moves by about zeta * 1e-9 of its offset: far below 1e-6 N s
IMPULSIVE = 1e-9
CLOSED_FORM_TOL = 1e-6
# relative shortfall of the default search against one with 8x the random schedules and
# offspring (measured on these cells: 2.5e-4 to 1.4e-3; the search is a random search plus an
# evolution strategy, not exact)
LIMIT_SEARCH_RTOL = 2e-3
# [m] tolerance of the independent Euler simulation of a schedule (1e-6 s steps over ~1 s)
EULER_TOL = 2e-5


def _onset(icp, left=(0.0, 0.084), right=(0.0, 0.0), left_grounded=True, air=0.0):
    a = jnp.asarray
    return limit.OnsetState(icp=Vec2(a(icp[0]), a(icp[1])), left=Vec2(a(left[0]), a(left[1])),
                            right=Vec2(a(right[0]), a(right[1])),
                            left_grounded=a(left_grounded), right_grounded=a(True),
                            air_time=a(air))


def _impulsive(direction_deg):
    rad = math.radians(direction_deg)
    return limit.PushProfile(direction=Vec2(jnp.asarray(math.cos(rad)), jnp.asarray(math.sin(rad))),
                             rate=jnp.asarray([1.0 / IMPULSIVE]), dt=jnp.asarray(IMPULSIVE))


def _bounds(t_min=0.1):
    b = limit.Bounds.of(set_by_name(Params(), "swing.t_min", t_min))
    return b.replace(v_max=jnp.asarray(1e9))  # steps as fast as t_min allows: Koolen's model


def _alternating(r, l_max, w, e, n):
    """The alternating-leg N-step lateral limits from the stance (inner) ankle, next step by
    the outer leg: D_in[n]; D_out[n] with the stance on the outer foot (docs/paper.md)."""
    d_in, d_out = [r], [r]
    for _ in range(n):
        d_in.append(max(d_in[-1], (d_out[-1] + l_max - r) * e + r))
        d_out.append(max(d_out[-1], (d_in[-2] - w - r) * e + r))
    return d_in


def test_closed_forms_lateral_and_sagittal(x64):
    """Impulsive push, feet on the floor, steps of exactly t_min: the computed limit is the
    alternating-leg recursion laterally and Koolen's recursion fore-aft, to 1e-6 N s, for one
    step and for N_STEPS steps."""
    p = Params()
    b = _bounds()
    zeta, m = float(b.zeta), float(p.robot.mass)
    e = math.exp(-zeta * 0.1)
    fn = jax.jit(limit.cell_limit)
    key = jax.random.PRNGKey(1)
    # lateral, toward the left (swing) foot; pre-push ICP 0.02 m from the pivot ankle
    res = fn(_onset((0.0, 0.02)), _impulsive(90.0), b, key)
    d = _alternating(0.036, 0.242, 0.084, e, limit.N_STEPS)
    assert abs(float(res["impulse_1step"]) - (d[1] - 0.02) * m * zeta) < CLOSED_FORM_TOL
    assert abs(float(res["impulse"]) - (d[limit.N_STEPS] - 0.02) * m * zeta) < CLOSED_FORM_TOL
    # Koolen's recursion is the 1-step limit here too (its later steps differ: they advance)
    dk, _ = capture.capture_distances(0.036, 0.242, 0.1, zeta)
    assert abs(float(res["impulse_1step"]) - (dk[1] - 0.02) * m * zeta) < CLOSED_FORM_TOL
    # fore-aft: every step advances reach.length, the sole's half length is r
    res = fn(_onset((0.01, 0.0), left=(0.0, 0.084)), _impulsive(0.0), b, key)
    dk, _ = capture.capture_distances(0.0495, 0.2, 0.1, zeta, n_max=limit.N_STEPS)
    assert abs(float(res["impulse_1step"]) - (dk[1] - 0.01) * m * zeta) < CLOSED_FORM_TOL
    assert abs(float(res["impulse"]) - (dk[limit.N_STEPS] - 0.01) * m * zeta) < CLOSED_FORM_TOL


def _simulate(onset, profile, b, start, wait, lateral, fore, impulse, k_capture):
    """Euler simulation of the ICP under the schedule's support edge, stopping after
    ``k_capture`` steps; returns the ICP's largest excess over the edge after the push (<= 0:
    captured), on the y axis of a lateral push. Independent of schedule_limit's closed form."""
    z, m = float(b.zeta), float(b.mass)
    r = float(b.sole_half.y)
    feet = {0: np.array([float(onset.left.x), float(onset.left.y)]),
            1: np.array([float(onset.right.x), float(onset.right.y)])}
    on = {0: bool(onset.left_grounded), 1: bool(onset.right_grounded)}
    events, t_now, foot = [], 0.0, int(start)
    for k in range(k_capture):
        stance = 1 - foot
        lift = -float(onset.air_time) if (k == 0 and not on[foot]) else t_now + wait[k]
        side = 1.0 if foot == 0 else -1.0
        target = feet[stance] + np.array([fore[k], side * lateral[k]])
        dist = float(np.linalg.norm(target - feet[foot]))
        land = max(lift + float(b.t_min), max(lift, t_now) + dist / float(b.v_max))
        events.append((max(lift, t_now), land, foot, stance, target))
        feet[foot] = target
        t_now, foot = land, stance
    dt = 1e-6
    rate, tick = np.asarray(profile.rate), float(profile.dt)
    t_push = len(rate) * tick
    xi, t, i = float(onset.icp.y), 0.0, 0
    pos = {0: np.array([float(onset.left.x), float(onset.left.y)]),
           1: np.array([float(onset.right.x), float(onset.right.y)])}
    sup = {f: on[f] for f in on}
    worst = -np.inf
    t_stop = max(t_now, t_push) + 0.3
    while t < t_stop:
        while i < len(events) and t >= events[i][1]:
            pos[events[i][2]] = events[i][4]
            sup = {0: True, 1: True}
            i += 1
        up = i < len(events) and t >= events[i][0]
        feet_on = [f for f in (0, 1) if sup[f] and not (up and f == events[i][2])]
        edge = max(pos[f][1] + r for f in feet_on)
        if t >= max(t_push, events[-1][1] if events else 0.0):  # every foot down, push over
            worst = max(worst, xi - edge)
        j = int(t / tick)
        force = impulse * (rate[j] if j < len(rate) else 0.0)
        xi += dt * (z * (xi - edge) + force / (m * z))
        t += dt
    return worst


def test_schedule_limit_matches_simulation(x64):
    """For a few schedules, 1 % below the closed-form limit the simulated ICP is captured and
    1 % above it is not: the linear capture condition is the dynamics'."""
    p = Params()
    b = limit.Bounds.of(p)
    dt = 0.01
    rate = np.zeros(12)
    rate[:10] = 1.0 / 0.1  # 0.1 s from the onset tick's start
    profile = limit.PushProfile(direction=Vec2(jnp.asarray(0.0), jnp.asarray(1.0)),
                                rate=jnp.asarray(rate), dt=jnp.asarray(dt))
    cases = [  # (onset, start, wait, lateral, capture after k steps)
        (_onset((0.0, 0.03)), 0, [0.0, 0.0, 0.0], [0.2, 0.084, 0.242], 1),
        (_onset((0.0, 0.03)), 0, [0.05, 0.0, 0.02], [0.242, 0.084, 0.2], 3),
        (_onset((0.0, 0.05), left=(0.0, 0.12), left_grounded=False, air=0.06), 0,
         [0.0, 0.0, 0.0], [0.22, 0.09, 0.242], 1),
    ]
    for onset, start, wait, lat, k in cases:
        n = limit.N_STEPS
        w = np.zeros(n)
        la = np.full(n, 0.084)
        w[:3], la[:3] = wait, lat
        ks = limit.schedule_limit(onset, profile, b, jnp.asarray(start), jnp.asarray(w),
                                  jnp.asarray(la), jnp.zeros(n))
        j = float(ks[k])
        assert j > 0
        assert _simulate(onset, profile, b, start, w, la, np.zeros(n), 0.99 * j, k) <= EULER_TOL
        assert _simulate(onset, profile, b, start, w, la, np.zeros(n), 1.01 * j, k) > EULER_TOL


def test_search_converged():
    """The default search against one with 8x the random schedules and offspring, on cells of
    the default gait (double support, early and late swing): no cell gains more than
    LIMIT_SEARCH_RTOL."""
    from lipmjax.sweep import limits as sweep_limits

    params = Params()
    trace = sweep_limits.recorded_cycle(params, "previous", 300)
    onsets = np.array([2.0, 2.05, 2.12, 2.2, 2.3, 2.41])
    args = (params, trace, np.repeat(onsets, 2), np.tile([0.05, 0.3], len(onsets)),
            ["toward_swing"] * (2 * len(onsets)))
    small = sweep_limits.cell_limits(*args)
    # the search's sizes are a static argument: a separate program, not the stored one
    big = sweep_limits.cell_limits(*args, seed=7, search=(8 * limit.N_RANDOM, limit.N_ROUNDS,
                                                          8 * limit.N_OFFSPRING))
    for col in ("limit_impulse", "limit_impulse_1step"):
        gain = (big[col] - small[col]) / big[col]
        assert gain.max() < LIMIT_SEARCH_RTOL, (col, gain)


def test_cells_searched_in_blocks_give_the_same_limits(monkeypatch):
    """A grid's cells searched in blocks (sweep.limits.LIMIT_CELLS_PER_CALL, the search's
    device memory bounded by the block) give each cell the limit of one call over all of them,
    bit for bit: every cell keeps its key of the whole grid's split."""
    from lipmjax.sweep import limits as sweep_limits

    params = Params()
    trace = sweep_limits.recorded_cycle(params, "proposed", 300)
    rng = np.random.default_rng(5)
    n = 300  # 384 padded: three blocks of 128, the last padded
    args = (params, trace, rng.uniform(2.0, 2.8, n), rng.choice([0.05, 0.1, 0.3], n),
            ["toward_swing"] * n)
    whole = sweep_limits.cell_limits(*args)
    monkeypatch.setattr(sweep_limits, "LIMIT_CELLS_PER_CALL", 128)
    blocks = sweep_limits.cell_limits(*args)
    for col, v in whole.items():
        np.testing.assert_array_equal(blocks[col], v, err_msg=col)


def test_limits_attached_in_streamed_batches_equal_the_table_attached_whole(tmp_path):
    """The cells table rewritten with the limit's columns in batches (attach_parquet, host
    memory bounded by the batch) reads back as the whole table attached at once
    (sweep.limits.attach): the same columns, dtypes and values, rows in order."""
    from lipmjax.sweep import limits as sweep_limits

    rng = np.random.default_rng(2)
    n = 1000
    table = pd.DataFrame({
        "method": pd.Categorical(rng.choice(["previous", "proposed"], n)),
        "duration": rng.choice([0.05, 0.1], n), "onset": rng.choice([2.0, 2.1, 2.2], n),
        "direction": "toward_swing", "impulse": rng.uniform(0, 4, n),
        "no_fall": rng.integers(0, 5, n)})
    lim = (table[["method", "duration", "onset", "direction"]].drop_duplicates()
           .reset_index(drop=True))
    lim["method"] = lim["method"].astype(str)
    lim["limit_impulse"] = rng.uniform(1, 5, len(lim))
    lim.loc[0, "limit_impulse"] = 0.0  # a zero limit: NaN share
    lim["limit_impulse_1step"] = lim["limit_impulse"] / 2
    lim["limit_steps"] = rng.integers(1, 4, len(lim))
    path = tmp_path / "cells.parquet"
    table.to_parquet(path, index=False)
    want = sweep_limits.attach(pd.read_parquet(path), lim)
    sweep_limits.attach_parquet(path, lim, batch_rows=128)  # 8 batches
    got = pd.read_parquet(path)
    assert list(got.columns) == list(want.columns)
    assert got["limit_share"].isna().any()
    for c in want.columns:
        assert got[c].dtype == want[c].dtype, c
    pd.testing.assert_frame_equal(got, want)


@pytest.mark.parametrize("target", ["icp", "regulator_zmp"])
def test_no_rollout_beats_its_limit(target):
    """Both methods, both landing rules, a few (duration, onset) cells of the default gait and
    impulses up to twice each cell's limit: no rollout recovers an impulse above its cell's
    limit (the committed check over every shipped sweep: docs/scripts/check_limit.py)."""
    from lipmjax.backends.point_mass import rollout
    from lipmjax.core.params import as_arrays
    from lipmjax.methods import Method
    from lipmjax.sweep import limits as sweep_limits

    params = set_by_name(Params(), "landing.target", target)
    params = set_by_name(params, "push.toward_swing", True)
    onsets = np.array([2.0, 2.1, 2.2, 2.3])
    durations = np.array([0.02, 0.1, 0.3])
    on, du = (a.ravel() for a in np.meshgrid(onsets, durations, indexing="ij"))
    frac = np.linspace(0.5, 2.0, 16)
    for method in ("previous", "proposed"):
        trace = sweep_limits.recorded_cycle(params, method, 400)
        lim = sweep_limits.cell_limits(params, trace, on, du, ["toward_swing"] * len(on))
        j = (lim["limit_impulse"][:, None] * frac[None, :]).ravel()
        onset_r, dur_r = np.repeat(on, len(frac)), np.repeat(du, len(frac))
        p = as_arrays(params)
        batch = p.replace(push=p.push.replace(magnitude=jnp.asarray(j / dur_r, jnp.float32),
                                              duration=jnp.asarray(dur_r, jnp.float32),
                                              onset=jnp.asarray(onset_r, jnp.float32)))
        axes = jax.tree_util.tree_map(lambda _: None, p)
        axes = axes.replace(push=axes.push.replace(magnitude=0, duration=0, onset=0))
        out = jax.jit(jax.vmap(lambda q, m=Method[method.upper()]: rollout(q, m, 500)[1],
                               in_axes=(axes,)))(batch)
        recovered = ~np.asarray(out.fell)
        share = np.repeat(frac[None, :], len(on), axis=0).ravel()
        assert not np.any(recovered & (share > 1.0)), (method, target)
        assert np.any(recovered)  # the check is not vacuous
