"""The ideal-controller limit of a push: the largest impulse after which *some* stepping
sequence still captures the LIPM, under the plant's own constraints and nothing else
(docs/paper.md, "Limits no controller can beat").

A cell of a map fixes the push's profile (duration, onset, direction) and the robot's state at
its onset (the method's unpushed gait: the ICP, where each foot is, which one is in the air and
for how long). Any controller of the model obeys:

- the LIPM with the push (eqs. 1-2 with the force of :mod:`lipmjax.core.push`, tick by tick);
- the ZMP inside the grounded soles (eq. 4; in double support their bounding box, a superset
  of the hull: a relaxation);
- alternating legs, each touchdown within the legs' reach of the stance foot
  (:func:`lipmjax.core.leg.reach_box`: lateral ``reach.width_min`` .. ``width_max`` on the leg's own
  side, fore-aft ``reach.length``);
- a touchdown no sooner than ``swing.t_min`` after the foot's lift and the sole moving at most
  ``swing.v_max`` horizontally (:mod:`lipmjax.core.leg`), counted from the foot's actual state at the
  onset: a foot already in the air may land as soon as both allow;
- a foot lifts only while the other one is on the floor.

Capture: once the push is over, the ICP inside the support region (then the ZMP can hold it).
For a fixed stepping schedule the best ZMP is always the support region's edge toward the push
(the ICP dynamics xi' = zeta (xi - p) + F / (m zeta) are monotone in p), the ICP is then linear
in the impulse J, and the capture condition is one linear inequality in J: the largest J of a
schedule is closed-form (:func:`schedule_limit`). The limit is the largest over schedules of up
to ``N_STEPS`` steps, found by random search and an evolution-strategy refinement over the step
times and places (:func:`cell_limit`), vectorised over the cells of a map (:func:`limits`).

Everything is pure JAX (vmap over cells); the closed forms of :mod:`lipmjax.core.capture` are its
checks in their limits (impulsive push, feet on the floor).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from lipmjax.core.struct import Struct, pytree_dataclass
from lipmjax.core.vec import Vec2

# steps considered after the onset: 7 covers three or four outward steps of either leg order
# (the alternating-leg limit converges geometrically, by e^(-2 zeta t_min) = 0.29 per pair)
N_STEPS = 7
# random schedules per cell and leg order, then rounds x offspring of the (1 + lambda)
# evolution strategy around the best one (tests/test_limit.py: a search with 8x the random
# schedules and offspring finds at most 0.14 % more, below its LIMIT_SEARCH_RTOL of 0.2 %)
N_RANDOM = 48
N_ROUNDS = 24
N_OFFSPRING = 16
# [s] the longest wait before a lift that the search considers (longer waits in double support
# only let the ICP diverge further once the push is over)
WAIT_MAX = 0.6
# a push component below this (of the unit direction) does not constrain its axis
AXIS_EPS = 1e-6


@pytree_dataclass
class OnsetState(Struct):
    """The robot at the start of the tick in which the push begins (one cell).

    Attributes:
      icp: Vec2 [m] world, the ICP (eqs. 19-20).
      left, right: Vec2 [m] world, the sole centres.
      left_grounded, right_grounded: () bool.
      air_time: () [s] how long the airborne foot has been in the air (counted from the start
        of its lift tick); 0 if both are grounded.
    """

    icp: Vec2
    left: Vec2
    right: Vec2
    left_grounded: jnp.ndarray
    right_grounded: jnp.ndarray
    air_time: jnp.ndarray


@pytree_dataclass
class PushProfile(Struct):
    """The push of one cell, per unit impulse.

    Attributes:
      direction: Vec2 [-] world, unit direction of the force.
      rate: (K,) [1/s] force per unit impulse in the ticks from the onset's tick on
        (sum(rate) dt = 1).
      dt: () [s] control period (tick length).
    """

    direction: Vec2
    rate: jnp.ndarray
    dt: jnp.ndarray


@pytree_dataclass
class Bounds(Struct):
    """What the plant allows (host values of the parameters, or traced).

    Attributes:
      zeta: () [1/s], mass: () [kg], sole_half: Vec2 [m], width_min, width_max, length: ()
      [m] the legs' reach, t_min: () [s], v_max: () [m/s] the swing's bounds.
    """

    zeta: jnp.ndarray
    mass: jnp.ndarray
    sole_half: Vec2
    width_min: jnp.ndarray
    width_max: jnp.ndarray
    length: jnp.ndarray
    t_min: jnp.ndarray
    v_max: jnp.ndarray

    @classmethod
    def of(cls, params) -> Bounds:
        """From :class:`lipmjax.core.params.Params` (its robot, reach and swing sections)."""
        robot, reach, swing = params.robot, params.reach, params.swing
        return cls(zeta=jnp.sqrt(robot.g / robot.z0), mass=jnp.asarray(robot.mass),
                   sole_half=Vec2.of(jnp.asarray(robot.sole_half)),
                   width_min=jnp.asarray(reach.width_min), width_max=jnp.asarray(reach.width_max),
                   length=jnp.asarray(reach.length), t_min=jnp.asarray(swing.t_min),
                   v_max=jnp.asarray(swing.v_max))


def push_integral(profile: PushProfile, zeta, t):
    """G(t) = int_0^t e^(-zeta s) rate(s) ds [-]: the push's discounted ICP drive per unit
    impulse up to ``t`` [s] after the onset tick's start (tick k carries ``rate[k]``)."""
    n = profile.rate.shape[0]
    k = jnp.arange(n, dtype=profile.rate.dtype)
    a = jnp.exp(-zeta * k * profile.dt)
    full = profile.rate * (a - jnp.exp(-zeta * (k + 1.0) * profile.dt)) / zeta
    cum = jnp.concatenate([jnp.zeros((1,), full.dtype), jnp.cumsum(full)])
    i = jnp.clip(jnp.floor(t / profile.dt), 0, n - 1).astype(jnp.int32)
    tc = jnp.clip(t, 0.0, n * profile.dt)
    return cum[i] + profile.rate[i] * (a[i] - jnp.exp(-zeta * jnp.maximum(tc, i * profile.dt))) / zeta


def _edge(u_left, u_right, r, on_left, on_right):
    """The support's edge toward the push on one mirrored axis: max over the feet in support
    of (u + r)."""
    low = -jnp.inf
    return jnp.maximum(jnp.where(on_left, u_left + r, low), jnp.where(on_right, u_right + r, low))


def schedule_limit(onset: OnsetState, profile: PushProfile, b: Bounds, start, wait, lateral,
                   fore):
    """The largest impulse [N s] after which the stepping schedule (``start`` foot first, then
    alternating; per step k a ``wait`` [s] before its lift once it may lift, its touchdown
    ``lateral`` [m] beside the stance foot on its own side and ``fore`` [m] ahead of it; (N,)
    each) leaves the ICP inside the support region once the push is over, capturing after each
    step k = 0..N (the schedule may stop there). Returns (N+1,) [N s]: the limit when capturing
    after k steps (-inf where the schedule is impossible: the first lift of a foot while the
    other is in the air).

    For the schedule the ZMP sits on the support's edge toward the push on each axis (the best
    any controller can do: the ICP is monotone in the ZMP), so with e^(-zeta t) xi(t) =
    xi0 - P(t) + J G(t) / (m zeta) (P the ZMP's discounted drive, G :func:`push_integral`) the
    capture condition xi(T) <= E at T = max(touchdown, end of push) gives
    J <= m zeta (E e^(-zeta T) + P(T) - xi0) / (c G(T)) on every axis the push drives (c its
    component); the least over axes.
    """
    z = b.zeta
    dirn = profile.direction
    comp = jnp.stack([jnp.abs(dirn.x), jnp.abs(dirn.y)])  # per-axis push components
    sign = jnp.stack([jnp.where(dirn.x < 0, -1.0, 1.0), jnp.where(dirn.y < 0, -1.0, 1.0)])
    r = jnp.stack([b.sole_half.x, b.sole_half.y])
    xi0 = sign * jnp.stack([onset.icp.x, onset.icp.y])
    # the push is over at the end of its last tick with a nonzero rate
    n = profile.rate.shape[0]
    t_push = jnp.max(jnp.where(profile.rate > 0, jnp.arange(1, n + 1), 0)) * profile.dt
    g_push = push_integral(profile, z, t_push)
    driven = comp > AXIS_EPS

    def drive(edge, a, t):  # int_a^t zeta e^(-zeta s) edge ds, per axis
        return edge * (jnp.exp(-z * a) - jnp.exp(-z * jnp.maximum(t, a)))

    def capture(edge, p_acc, t_land):
        t_cap = jnp.maximum(t_land, t_push)
        num = edge * jnp.exp(-z * t_cap) + p_acc + drive(edge, t_land, t_cap) - xi0
        g = jnp.where(t_land > t_push, push_integral(profile, z, t_cap), g_push)
        den = jnp.where(driven, comp, 1.0) * g / (b.mass * z)
        return jnp.min(jnp.where(driven, num / den, jnp.inf))

    def edges(pos, on):  # pos (2 feet, 2 axes) world; on (2,) bool
        u = sign * pos
        return _edge(u[0], u[1], r, on[0], on[1])

    # the scan's carry in the dtype its steps produce: the onset state may be float32 (the
    # sweep's rollout dtype) while the schedule is float64 (x64 sweeps' random search)
    ft = jnp.result_type(onset.left.x, wait, lateral, fore)
    pos0 = jnp.stack([jnp.stack([onset.left.x, onset.left.y]),
                      jnp.stack([onset.right.x, onset.right.y])]).astype(ft)
    on0 = jnp.stack([onset.left_grounded, onset.right_grounded])
    first = capture(edges(pos0, on0), jnp.zeros(2, ft), jnp.zeros((), ft))

    def one_step(carry, xs):
        pos, on, p_acc, t_now, ok = carry
        k, w, lat, fo = xs
        f = jnp.where(k % 2 == 0, start, 1 - start)  # the stepping foot (0 left, 1 right)
        is_left = f == 0
        foot, stance = jnp.where(is_left, pos[0], pos[1]), jnp.where(is_left, pos[1], pos[0])
        foot_on = jnp.where(is_left, on[0], on[1])
        ok = ok & jnp.where(is_left, on[1], on[0])  # a foot lifts only while the other supports
        # a foot already in the air (only at the onset) is lifted and may move from the onset on
        lift = jnp.where(foot_on, t_now + w, -onset.air_time)
        move_from = jnp.maximum(lift, t_now)
        side = jnp.where(is_left, 1.0, -1.0)  # the left foot stays on the +y side
        target = stance + jnp.stack([fo, side * lat])
        dist = jnp.sqrt(jnp.sum((target - foot) ** 2) + 1e-30)
        land = jnp.maximum(lift + b.t_min, move_from + dist / b.v_max)
        # the support until the lift, then the stance foot alone until the touchdown
        p_acc = p_acc + drive(edges(pos, on), t_now, move_from)
        p_acc = p_acc + drive(edges(pos, jnp.stack([~is_left, is_left])), move_from, land)
        pos = jnp.where(is_left, jnp.stack([target, pos[1]]), jnp.stack([pos[0], target]))
        on = jnp.ones(2, bool)
        value = jnp.where(ok, capture(edges(pos, on), p_acc, land), -jnp.inf)
        return (pos, on, p_acc, land, ok), value

    carry = (pos0, on0, jnp.zeros(2, ft), jnp.zeros((), ft), jnp.ones((), bool))
    _, values = jax.lax.scan(one_step, carry, (jnp.arange(wait.shape[0]), wait, lateral, fore))
    return jnp.concatenate([first[None], values])


def _decode(x, b: Bounds):
    """A schedule from a point of the unit cube [0, 1]^(3 N): (wait, lateral, fore)."""
    w, lat, fo = x[:N_STEPS], x[N_STEPS:2 * N_STEPS], x[2 * N_STEPS:]
    return (WAIT_MAX * w**2, b.width_min + (b.width_max - b.width_min) * lat,
            b.length * (2.0 * fo - 1.0))


def _canonical(profile: PushProfile) -> jnp.ndarray:
    """Schedules to seed the search with: no waits, every step at the reach's lateral extremes
    (wide or narrow, alternately) and fore-aft at 0 or the reach's end toward the push."""
    fwd = jnp.where(profile.direction.x < 0, 0.0, 1.0)
    alt = jnp.arange(N_STEPS) % 2
    rows = []
    for lat in (1.0 - alt, alt, jnp.ones(N_STEPS), jnp.zeros(N_STEPS)):
        for fo in (jnp.full(N_STEPS, 0.5), jnp.full(N_STEPS, fwd)):
            rows.append(jnp.concatenate([jnp.zeros(N_STEPS), lat, fo]))
    return jnp.stack(rows)


def cell_limit(onset: OnsetState, profile: PushProfile, b: Bounds, key,
               search: tuple[int, int, int] | None = None) -> dict:
    """The ideal-controller limit of one cell: the largest :func:`schedule_limit` over both leg
    orders and the schedules found by a random search refined by a (1 + lambda) evolution
    strategy. Returns {"impulse": the limit [N s] (any number of steps up to ``N_STEPS``),
    "impulse_1step": the limit with at most one step [N s], "steps": steps of the best
    schedule}. ``search``: (random schedules, rounds, offspring per round), static; default
    (``N_RANDOM``, ``N_ROUNDS``, ``N_OFFSPRING``)."""
    n_random, n_rounds, n_offspring = search or (N_RANDOM, N_ROUNDS, N_OFFSPRING)

    def value(x, start, one_step):
        ks = schedule_limit(onset, profile, b, start, *_decode(x, b))
        return jnp.where(one_step, jnp.max(ks[:2]), jnp.max(ks)), ks

    def one_search(start, one_step, key):
        k_rand, k_es = jax.random.split(key)
        dim = 3 * N_STEPS
        xs = jnp.concatenate([_canonical(profile), jax.random.uniform(k_rand, (n_random, dim))])
        vals, _ = jax.vmap(lambda x: value(x, start, one_step))(xs)
        best = xs[jnp.argmax(vals)]
        best_v = jnp.max(vals)

        def round_(i, carry):
            best, best_v, key = carry
            key, sub = jax.random.split(key)
            sigma = 0.3 * (0.01 ** (i / max(n_rounds - 1, 1)))
            kids = jnp.clip(best + sigma * jax.random.normal(sub, (n_offspring, dim)), 0.0, 1.0)
            v, _ = jax.vmap(lambda x: value(x, start, one_step))(kids)
            j = jnp.argmax(v)
            better = v[j] > best_v
            return (jnp.where(better, kids[j], best), jnp.where(better, v[j], best_v), key)

        best, best_v, _ = jax.lax.fori_loop(0, n_rounds, round_, (best, best_v, k_es))
        return best_v, value(best, start, one_step)[1]

    # both leg orders, each for the any-step and the one-step limit: four searches
    start = jnp.array([0, 1, 0, 1])
    one_step = jnp.array([False, False, True, True])
    v, ks = jax.vmap(one_search)(start, one_step, jax.random.split(key, 4))
    best = jnp.argmax(v[:2])
    return {"impulse": jnp.maximum(jnp.max(v), 0.0),
            "impulse_1step": jnp.maximum(jnp.max(v[2:]), 0.0),
            "steps": jnp.argmax(ks[best]).astype(jnp.int32)}


def limits(onsets: OnsetState, profiles: PushProfile, b: Bounds, key,
           search: tuple[int, int, int] | None = None) -> dict:
    """:func:`cell_limit` of every cell (leaves of ``onsets`` and ``profiles`` carry a leading
    cell axis; ``b`` is shared; ``search`` static), cell i searched with the i-th of
    ``jax.random.split(key, cells)``. Pure: callers jit."""
    keys = jax.random.split(key, profiles.rate.shape[0])
    return limits_of_keys(onsets, profiles, b, keys, search)


def limits_of_keys(onsets: OnsetState, profiles: PushProfile, b: Bounds, keys,
                   search: tuple[int, int, int] | None = None) -> dict:
    """:func:`limits` with each cell's key given (``keys``: one per cell), so that a block of
    a grid's cells is searched exactly as in one call over all of them. Pure: callers jit."""
    return jax.vmap(lambda o, p, k: cell_limit(o, p, b, k, search))(onsets, profiles, keys)
