"""The backend registry (lipmjax/backends/__init__.py): names, errors, one signature, one outcome schema."""

from __future__ import annotations

import dataclasses
import inspect
import subprocess
import sys

import jax
import pytest

from lipmjax import Method, Params, backends
from lipmjax.core.outcome import Outcome
from lipmjax.core.params import as_arrays
from lipmjax.scenarios.config import SweepSection

# The point-mass signatures every backend repeats (its own parameters may follow).
SIGNATURES = {
    "init": ["params"],
    "step": ["params", "state", "method", "record"],
    "rollout": ["params", "method", "n_steps", "record"],
    "finish": ["params", "state"],
}


def test_the_sweep_config_takes_every_registered_backend_and_only_those():
    """sweep.backend is checked against the registry (no list of names to keep in step): a
    backend registered later is accepted, an unknown one is refused naming the allowed."""
    base = {"name": "b", "methods": ["previous"], "horizon": 1.0, "output": "o"}
    for name in backends.names():
        assert SweepSection(**base, backend=name).backend == name
    with pytest.raises(ValueError, match="unknown backend 'brax'; allowed: 'point_mass', 'mjx'"):
        SweepSection(**base, backend="brax")
    extra = backends.register(dataclasses.replace(backends.get("point_mass"), name="twin"))
    try:
        assert SweepSection(**base, backend="twin").backend == "twin"
    finally:
        backends.BACKENDS.pop(extra.name)


def test_unknown_backend_names_the_allowed_ones():
    with pytest.raises(ValueError, match="unknown backend 'brax'; allowed: 'point_mass', 'mjx'"):
        backends.get("brax")


def test_outcome_schema():
    assert backends.OUTCOME_FIELDS == tuple(f.name for f in dataclasses.fields(Outcome))
    assert all(b.outcome is Outcome for b in backends.BACKENDS.values())


def test_point_mass_does_not_import_mujoco():
    code = ("import sys; from lipmjax import backends; b = backends.get('point_mass'); "
            "b.rollout, b.finish, b.batched_rollout; assert 'mujoco' not in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True)


@pytest.mark.parametrize("name", backends.names())
def test_one_signature(name):
    b = backends.get(name)
    if name == "mjx":
        pytest.importorskip("mujoco.mjx")
    for fn, params in SIGNATURES.items():
        got = list(inspect.signature(getattr(b, fn)).parameters)
        assert got[:len(params)] == params, (name, fn, got)
        assert all(inspect.signature(getattr(b, fn)).parameters[p].default is not
                   inspect.Parameter.empty for p in got[len(params):]), (name, fn, got)


def test_point_mass_rollout_ends_with_finish():
    b = backends.get("point_mass")
    params = as_arrays(Params())
    # the CLI's default horizon, so that the rollout tests of the CLI compile the same program
    state, out, trace = jax.jit(b.rollout, static_argnums=(1, 2, 3))(params, Method.PROPOSED,
                                                                      500, False)
    assert trace is None and isinstance(out, b.outcome)
    again, out2 = b.finish(params, state)
    assert bool(out2.regained) == bool(out.regained)
