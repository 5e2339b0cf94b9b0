"""Comparing a kernel run with its pure-Python twin, array for array."""

import numpy as np

from sensecost.agents import train_agent
from sensecost.agents.run import RunResult


def assert_identical(a: RunResult, b: RunResult) -> None:
    """Same arrays (``RunResult.to_arrays``), same dtypes and shapes, same bytes (floats
    compared bit for bit, so even -0.0 against 0.0 differs)."""
    xa, xb = a.to_arrays(), b.to_arrays()
    assert xa.keys() == xb.keys()
    for name in xa:
        assert xa[name].dtype == xb[name].dtype, name
        assert xa[name].shape == xb[name].shape, name
        if xa[name].tobytes() != xb[name].tobytes():
            np.testing.assert_array_equal(xa[name], xb[name], err_msg=name, strict=True)
            raise AssertionError(f"{name}: equal values, different bits (signed zeros?)")


def run_both(mdp, params, **kw):
    """(kernel run, reference run) of the same configuration and seed."""
    kw = {"episodes": 120, "seed": 7, "eval_every": 25, "eval_episodes": 3, **kw}
    return train_agent(mdp, params, **kw), train_agent(mdp, params, impl="reference", **kw)
