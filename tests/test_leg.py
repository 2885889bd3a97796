"""The legs' bounds on the plant (lipmjax/core/leg.py) and the labels that read the feet: steps
counted by lift or by shift, ``regained`` on every steady gait, pedi2's fore-aft landing."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from lipmjax.backends.point_mass import rollout
from lipmjax.core import landing, leg, outcome
from lipmjax.core.params import LandingTarget, Params, as_arrays, set_by_name
from lipmjax.core.vec import Vec2
from lipmjax.methods import Method

# [m] float32 rounding of sole positions of order 0.3 m after a clip or a scaled step
POS_EPS = 1e-6


def _pushed_batch(method: str, target: str, n_ticks: int = 450, step_shift: float = 0.02):
    """Recorded rollouts of strong and weak toward-swing pushes at onsets over a step cycle."""
    base = set_by_name(set_by_name(Params(), "landing.target", target), "push.toward_swing", True)
    base = set_by_name(base, "falls.step_shift", step_shift)
    mag, dur, on = np.meshgrid([10.0, 30.0, 60.0, 120.0], [0.05, 0.2], np.linspace(2.0, 2.6, 7),
                               indexing="ij")
    p = as_arrays(base)
    batch = p.replace(push=p.push.replace(
        magnitude=jnp.asarray(mag.ravel(), jnp.float32), duration=jnp.asarray(dur.ravel(), jnp.float32),
        onset=jnp.asarray(on.ravel(), jnp.float32)))
    axes = jax.tree_util.tree_map(lambda _: None, p)
    axes = axes.replace(push=axes.push.replace(magnitude=0, duration=0, onset=0))
    fn = jax.jit(jax.vmap(lambda q: rollout(q, Method[method.upper()], n_ticks, True)[1:],
                          in_axes=(axes,)))
    return base, fn(batch)


@pytest.mark.parametrize("method", ["previous", "proposed"])
def test_plant_respects_the_legs(method):
    """Pushed rollouts under both landing rules, read off their traces: the swing sole never
    leaves the reach box of its pivot, never moves faster than swing.v_max, and never touches
    down sooner than swing.t_min after it lifted (counted from the start of the lift tick)."""
    for target in ("icp", "regulator_zmp"):
        params, (out, tr) = _pushed_batch(method, target)
        feet = np.asarray(tr.foot_pos, np.float64)  # (batch, T, 2, 3), at each tick's start
        pivot = np.asarray(tr.pivot)  # the tick's pivot (after switching)
        fell = np.asarray(tr.fell)
        dt, reach = float(params.dt), params.reach
        b, t = np.meshgrid(np.arange(feet.shape[0]), np.arange(feet.shape[1] - 1), indexing="ij")
        piv = pivot[:, :-1]
        sw_end = feet[b, t + 1, 1 - piv]  # the swing sole at the tick's end
        sw_start = feet[b, t, 1 - piv]
        pv = feet[b, t + 1, piv]
        alive = ~fell[:, :-1]
        side = np.where(piv == 1, 1.0, -1.0)  # the left foot swings when the right one pivots
        lateral = side * (sw_end[..., 1] - pv[..., 1])
        assert np.all(lateral[alive] >= float(reach.width_min) - POS_EPS)
        assert np.all(lateral[alive] <= float(reach.width_max) + POS_EPS)
        assert np.all(np.abs(sw_end[..., 0] - pv[..., 0])[alive] <= float(reach.length) + POS_EPS)
        # speed, on ticks without a pivot switch (at a switch the swing foot changes)
        same = (pivot[:, 1:] == pivot[:, :-1]) & alive
        step = np.linalg.norm(sw_end[..., :2] - sw_start[..., :2], axis=-1)
        assert np.all(step[same] <= float(params.swing.v_max) * dt + POS_EPS)
        # swing time: each foot's airborne runs (z > 0 at tick starts) last >= t_min
        z = feet[..., 2]
        for i in range(z.shape[0]):
            for f in (0, 1):
                up = np.concatenate([[False], z[i, :, f] > 0, [False]])
                starts, stops = np.flatnonzero(~up[:-1] & up[1:]), np.flatnonzero(up[:-1] & ~up[1:])
                for a, c in zip(starts, stops):
                    if c < z.shape[1] and not fell[i, c - 1]:
                        # airborne at tick starts a .. c - 1: lifted in tick a - 1, landed in c - 1
                        assert (c - (a - 1)) * dt >= float(params.swing.t_min) - 1e-9
        assert np.any(np.asarray(out.steps) > 0)


def test_bound_swing_clips_speed_and_reach():
    """The stage itself: a step beyond the reach is clipped onto it, a fast one is slowed to
    v_max dt, and the velocity is then the bounded displacement over dt."""
    p = Params()
    from lipmjax.core.vec import Vec3

    old = Vec3(jnp.asarray(0.0), jnp.asarray(-0.084), jnp.asarray(0.01))  # right foot, left pivot
    far = Vec3(jnp.asarray(0.0), jnp.asarray(-0.4), jnp.asarray(0.01))
    pos, vel = leg.bound_swing(old, far, far * 0.0, jnp.asarray(0), Vec2(jnp.asarray(0.0),
                               jnp.asarray(0.0)), p.reach, p.swing, p.dt)
    assert float(pos.y) == pytest.approx(-0.084 - float(p.swing.v_max) * float(p.dt))
    assert float(vel.y) == pytest.approx(-float(p.swing.v_max))
    near = Vec3(jnp.asarray(0.0), jnp.asarray(-0.07), jnp.asarray(0.01))  # inside width_min
    pos, _ = leg.bound_swing(old, near, near * 0.0, jnp.asarray(0), Vec2(jnp.asarray(0.0),
                             jnp.asarray(0.0)), p.reach, p.swing, p.dt)
    assert float(pos.y) == pytest.approx(-float(p.reach.width_min))


def test_low_wide_step_counts():
    """A touchdown after a lift below falls.step_lift counts as a step when it lands at least
    falls.step_shift from where the sole left the floor, and not when it relands in place."""
    out = outcome.init_outcome(jnp.float32).replace(swing_peak=jnp.asarray(0.0047))
    kw = dict(t_next=1.0, code=jnp.asarray(0), touchdown=jnp.asarray(True), swing_z=0.0,
              step_lift=0.005, step_shift=0.02, saturated=False, icp_out=0.0, width=0.0,
              impulse=Vec2(0.0, 0.0), dt=0.01)
    lift = Vec2(jnp.asarray(0.0), jnp.asarray(-0.042))
    wide = outcome.update(out, lift_xy=lift, land_xy=lift + Vec2(0.0, -0.0315), **kw)
    assert int(wide.steps) == 1
    same = outcome.update(out, lift_xy=lift, land_xy=lift + Vec2(0.0, -0.005), **kw)
    assert int(same.steps) == 0


def test_low_wide_step_in_a_rollout():
    """In pushed rollouts of the previous method, counting steps by shift as well as by lift
    adds steps (the class of its 30 N x 0.1 s push at 2.65 s, a 4.7 mm lift that moved the foot
    31.5 mm outward): touchdowns that rose less than step_lift but moved the sole."""
    _, (new, _) = _pushed_batch("previous", "icp")
    _, (old, _) = _pushed_batch("previous", "icp", step_shift=1e3)  # lift height only
    assert np.all(np.asarray(new.steps) >= np.asarray(old.steps))
    assert (np.asarray(new.steps) - np.asarray(old.steps)).sum() > 0


def test_regained_on_every_steady_gait():
    """Unpushed, with any rho and k the oscillator allows (a cycle, a tiny cycle whose feet
    barely lift, a large one, or none): both methods stand and are 'regained' at the end."""
    cases = [(0.37, 1.0), (0.4, 1.0), (0.5, 1.0), (0.7, 1.0), (1.0, 1.0), (2.0, 1.0),
             (0.2, 2.0), (3.0, 0.5), (0.0, 1.0), (0.3, 1.0)]
    base = as_arrays(Params())
    rho = jnp.asarray([[0.0, r] for r, _ in cases], jnp.float32)
    k = jnp.asarray([k for _, k in cases], jnp.float32)
    batch = base.replace(oscillator=base.oscillator.replace(rho=rho, k=k))
    axes = jax.tree_util.tree_map(lambda _: None, base)
    axes = axes.replace(oscillator=axes.oscillator.replace(rho=0, k=0))
    for method in (Method.PREVIOUS, Method.PROPOSED):
        out = jax.jit(jax.vmap(lambda q, m=method: rollout(q, m, 800)[1], in_axes=(axes,)))(batch)
        assert not np.asarray(out.fell).any(), method
        assert np.asarray(out.regained).all(), (method, np.asarray(out.regained))
    assert math.exp(-1.0) > 0.3  # (0.3, 1): no cycle, at rest


def test_regulator_lands_fore_aft_at_the_capture_point():
    """pedi2's rule fore-aft: the capture point itself (sagittal poles (1, 0), x_d following
    the COM), not (q + 1) times its offset; both rules then bounded by the reach."""
    icp = Vec2(jnp.asarray(0.1), jnp.asarray(0.0))
    reg = Vec2(jnp.asarray(0.25), jnp.asarray(-0.05))
    reach = Params().reach
    for target in (LandingTarget.ICP, LandingTarget.REGULATOR_ZMP):
        xy = landing.landing_position(jnp.asarray(int(target)), icp, reg,
                                      Vec2(jnp.asarray(0.0), jnp.asarray(0.042)), -1.0,
                                      jnp.asarray(-0.042), reach)
        assert float(xy.x) == pytest.approx(0.1)
    far = Vec2(jnp.asarray(0.5), jnp.asarray(0.0))
    xy = landing.landing_position(jnp.asarray(int(LandingTarget.REGULATOR_ZMP)), far, reg,
                                  Vec2(jnp.asarray(0.0), jnp.asarray(0.042)), -1.0,
                                  jnp.asarray(-0.042), reach)
    assert float(xy.x) == pytest.approx(float(reach.length))
