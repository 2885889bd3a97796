"""Tuning scan of the proposed method (docs/tuning.md): in-place acceptance of 648 gain sets,
then the no-fall fraction over 180 lateral pushes among those that pass. Run: python docs/scripts/tune_proposed.py"""

import itertools
import time

import jax
import jax.numpy as jnp
import numpy as np

from lipmjax import Method, Params
from lipmjax.backends.point_mass import rollout
from lipmjax.core.params import as_arrays

base = as_arrays(Params())
tun = list(
    itertools.product(
        [60, 100, 150],
        [0.1, 0.2, 0.5],
        [10, 20, 40, 80],
        [0.1, 0.3, 1.0],
        [0, 100, 300],
        [1.5, 3.0],
    )
)
mags = np.linspace(4, 80, 20)
durs = np.array([0.05, 0.1, 0.2])
ons = 5.0 + np.linspace(0, 0.835 / 2, 3, endpoint=False)
pushes = list(itertools.product(mags, durs, ons))
T = jnp.array(tun, jnp.float32)
P = jnp.array(pushes, jnp.float32)


def cfg(t):
    return base.replace(
        proposed=base.proposed.replace(v_max=t[0], a=t[1], k_p=t[2], c=t[3], b=t[4], v_xy_max=t[5])
    )


def inplace(t):
    st, out, tr = rollout(cfg(t), Method.PROPOSED, 2000, record=True)
    late = tr.t > 10
    h = jnp.where(late, tr.foot_pos[:, :, 2].max(1), 0).max()
    amp = jnp.where(late, jnp.abs(tr.command.zmp.y), 0).max()
    return (~out.fell) & (h >= 0.8 * 0.025) & (h <= 1.05 * 0.025) & (
        jnp.abs(amp / 0.042 - 1) < 0.02
    ) & (out.steps >= 40), h


def pushed(t, pp):
    p = cfg(t)
    p = p.replace(
        push=p.push.replace(
            magnitude=pp[0], duration=pp[1], onset=pp[2], toward_swing=jnp.array(True)
        )
    )
    return rollout(p, Method.PROPOSED, 800)[1].fell


t0 = time.time()
ok, h = jax.jit(jax.vmap(inplace))(T)
ok = np.asarray(ok)
print("inplace ok", ok.sum(), "of", len(tun), time.time() - t0)
f = jax.jit(jax.vmap(lambda t: jax.vmap(lambda pp: pushed(t, pp))(P)))
t0 = time.time()
fell = np.asarray(f(T))
print("push scan", time.time() - t0, fell.size * 800 / (time.time() - t0), "steps/s")
nofall = 1 - fell.mean(1)
order = np.argsort(-nofall * ok)
for i in order[:15]:
    print(tun[i], ok[i], round(float(h[i]) / 0.025, 3), nofall[i])


# previous
def pushed_prev(pp):
    p = base.replace(
        push=base.push.replace(
            magnitude=pp[0], duration=pp[1], onset=pp[2], toward_swing=jnp.array(True)
        )
    )
    return rollout(p, Method.PREVIOUS, 800)[1].fell


fp = np.asarray(jax.jit(jax.vmap(pushed_prev))(P))
print("previous nofall", 1 - fp.mean())
i = order[0]
print("best: prop recovers & prev falls", ((~fell[i]) & fp).sum(), "reverse", (fell[i] & ~fp).sum())
