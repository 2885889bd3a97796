"""The three optimisers of ``lipmjax tune``, on one budget of training rollouts (docs/tune.md).

All three search the unit box of the bounds (:class:`Space`: log scale for bounds spanning a
factor 10 or more), start by evaluating the default gains (clipped into the bounds), and call
``evaluate`` / ``gradient`` callbacks that run the rollouts, check the constraints and record the
history; they stop before a step would exceed the budget.

- ``gradient``: Adam (optax) ascending the smooth no-fall fraction of :mod:`lipmjax.backends.margin`,
  each step projected back onto the box (the bounds are enforced by clipping) and below the
  tracking loop's stability limits (``objective.project_stable``), so that it slides along them.
  A step to a candidate that fails the in-place acceptance is undone and the step size halved
  (doubled again after an accepted one).
- ``cmaes``: CMA-ES (the maintained ``cma`` package, its own box bounds) on the hard no-fall
  fraction; a candidate that fails a constraint scores below every feasible one.
- ``random``: uniform samples in the box, the floor any optimiser must beat.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from lipmjax.scenarios.tune_config import gain_scale

INFEASIBLE = -1.0  # the score of a candidate that fails a constraint (fractions are in [0, 1])


@dataclasses.dataclass(frozen=True)
class Space:
    """The search box: per gain its dotted name, bounds and scale ("log" or "linear")."""

    names: tuple[str, ...]
    low: np.ndarray
    high: np.ndarray
    log: np.ndarray

    @classmethod
    def from_bounds(cls, gains: dict[str, list[float]]) -> Space:
        names = tuple(gains)
        low = np.array([gains[n][0] for n in names], np.float64)
        high = np.array([gains[n][1] for n in names], np.float64)
        log = np.array([gain_scale(lo, hi) == "log" for lo, hi in zip(low, high)])
        return cls(names, low, high, log)

    def to_unit(self, x) -> np.ndarray:
        x = np.clip(np.asarray(x, np.float64), self.low, self.high)
        lin = (x - self.low) / (self.high - self.low)
        lg = (np.log(x) - np.log(np.where(self.log, self.low, 1.0))) / np.where(
            self.log, np.log(self.high / np.where(self.log, self.low, 1.0)), 1.0)
        return np.where(self.log, lg, lin)

    def from_unit(self, u, xp=np):
        """Gains from unit-box coordinates (``xp``: numpy or jax.numpy, for gradients)."""
        u = xp.clip(u, 0.0, 1.0)
        lin = self.low + u * (self.high - self.low)
        safe_low = np.where(self.log, self.low, 1.0)
        lg = xp.exp(np.log(safe_low) + u * np.log(np.where(self.log, self.high, 1.0) / safe_low))
        return xp.where(self.log, lg, lin)


def run_gradient(space: Space, u0, budget: int, batch: int, lr: float, gradient, accept,
                 project=None):
    """Adam on the unit box. ``gradient(u) -> (smooth, hard, grad_u)`` runs ``batch`` rollouts;
    ``accept(u, smooth, hard) -> bool`` checks the constraints and records the candidate;
    ``project(u) -> u`` (optional) moves a step back inside the analytic constraints (the
    stability limits). A rejected step is undone and the step size halved; an accepted one
    doubles it again, up to the learning rate."""
    import optax

    opt = optax.adam(lr)
    u = np.asarray(u0, np.float64)
    state = opt.init(u)
    used, scale, last_ok = 0, 1.0, None
    while used + batch <= budget:
        smooth, hard, g = gradient(u)
        used += batch
        ok = accept(u, smooth, hard, used)
        if ok:
            last_ok, scale = u, min(1.0, scale * 2.0)
        elif last_ok is not None:
            u, scale = last_ok, scale * 0.5
        g = np.nan_to_num(np.asarray(g, np.float64))
        updates, state = opt.update(-g, state, u)  # ascent
        u = np.clip(u + scale * np.asarray(updates), 0.0, 1.0)
        if project is not None:
            u = project(u)
    return used


def run_cmaes(space: Space, u0, budget: int, batch: int, popsize: int, sigma0: float, seed: int,
              evaluate):
    """CMA-ES on the hard score. ``evaluate(U, used_after) -> scores`` (INFEASIBLE for a failed
    constraint) runs ``len(U) * batch`` rollouts; the default ``u0`` is evaluated first."""
    import cma

    used = batch
    evaluate(np.asarray([u0]), used)
    opts = {"bounds": [0.0, 1.0], "seed": seed + 1, "verbose": -9}
    if popsize:
        opts["popsize"] = popsize
    es = cma.CMAEvolutionStrategy(list(np.asarray(u0, np.float64)), sigma0, opts)
    while used + es.popsize * batch <= budget:
        cands = np.asarray(es.ask())
        used += len(cands) * batch
        scores = np.asarray(evaluate(cands, used), np.float64)
        es.tell(list(cands), list(-scores))  # cma minimises
    return used


def run_random(space: Space, u0, budget: int, batch: int, popsize: int, seed: int, evaluate):
    """Uniform samples in the unit box, ``popsize`` per evaluation; the default first."""
    rng = np.random.default_rng(seed)
    used = batch
    evaluate(np.asarray([u0]), used)
    k = popsize or default_popsize(len(space.names))
    while used + batch <= budget:
        n = min(k, (budget - used) // batch)
        cands = rng.uniform(0.0, 1.0, (n, len(space.names)))
        used += n * batch
        evaluate(cands, used)
    return used


def default_popsize(dim: int) -> int:
    """CMA-ES's default population, 4 + floor(3 ln dim)."""
    return 4 + int(3 * math.log(dim))
