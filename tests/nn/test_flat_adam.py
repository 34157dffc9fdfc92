"""Adam over one flat vector: the very numbers of one Adam update per array, bit for bit.

``per_array_adam`` is the update written array by array, in the operation order of the flat one
(the order decides the last bit): the gradient's norm as the dot product of the arrays' row-major
concatenation, the step size with both bias corrections folded in, the update computed in
float64 (the step size is a float64 scalar) and rounded into the parameter.
"""
from __future__ import annotations

import numpy as np
import pytest

from wdail_np.nn.mlp import MLP
from wdail_np.nn.optim import Adam


def per_array_adam(params, grads, state, lr, b1, b2, eps, max_grad_norm=None):
    """One Adam step per array (in place); ``state`` = {"t", "m", "v"}. Returns the norm."""
    state["t"] += 1
    t = state["t"]
    c1, c2 = 1.0 - b1 ** t, 1.0 - b2 ** t
    step, eps_t = lr * np.sqrt(c2) / c1, eps * np.sqrt(c2)
    g = {k: np.array(grads[k], order="C") for k in params}
    flat = np.concatenate([np.ravel(g[k]) for k in params])
    norm = float(np.sqrt(np.dot(flat, flat)))
    if max_grad_norm is not None and norm > max_grad_norm:
        for k in g:
            g[k] = g[k] * (max_grad_norm / (norm + 1e-12))
    for k in params:
        m, v = state["m"][k], state["v"][k]
        m *= b1
        m += (1.0 - b1) * g[k]
        v *= b2
        v += (1.0 - b2) * (g[k] * g[k])
        params[k] -= step * m / (np.sqrt(v) + eps_t)
    return norm


def _params(rng, dtype):
    """A network's parameters, one of them column-major as the orthogonal init leaves a wide W0."""
    p = MLP((5, 7, 3)).init(rng, dtype=dtype)
    p["W0"] = np.asfortranarray(p["W0"])
    p["log_std"] = np.zeros(3, dtype=dtype)
    return p


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
@pytest.mark.parametrize("bound", [False, True])
@pytest.mark.parametrize("max_grad_norm", [None, 0.5])
def test_flat_adam_equals_per_array_adam_bit_for_bit(dtype, bound, max_grad_norm):
    rng = np.random.default_rng(3)
    params = _params(rng, dtype)
    ref = {k: v.copy(order="K") for k, v in params.items()}
    lr, b1, b2, eps = 3e-3, 0.9, 0.999, 1e-5
    opt = Adam(params, lr=lr, betas=(b1, b2), eps=eps)
    if bound:
        opt.bind(params)
    state = {"t": 0, "m": {k: np.zeros_like(v) for k, v in ref.items()},
             "v": {k: np.zeros_like(v) for k, v in ref.items()}}
    for i in range(6):
        grads = {k: (3.0 * rng.standard_normal(v.shape)).astype(dtype) for k, v in ref.items()}
        if bound and i % 2:  # gradients written into the optimiser's flat vector, as PPO does
            views = opt.grad_views()
            for k in views:
                views[k][...] = grads[k]
            grads = views
        n_ref = per_array_adam(ref, grads, state, lr, b1, b2, eps, max_grad_norm)
        n = opt.step(params, grads, max_grad_norm=max_grad_norm)
        assert n == n_ref
        for k in ref:
            assert params[k].dtype == ref[k].dtype
            np.testing.assert_array_equal(params[k], ref[k], err_msg=f"{k} after step {i + 1}")
            np.testing.assert_array_equal(opt.m[k], state["m"][k])
            np.testing.assert_array_equal(opt.v[k], state["v"][k])


def test_bind_makes_the_parameters_views_and_every_one_moves():
    rng = np.random.default_rng(4)
    params = _params(rng, np.float64)
    opt = Adam(params, lr=1e-3)
    opt.bind(params)
    for k, p in params.items():
        if k == "W0":  # column-major: kept as it is (its own memory order), copied in and out
            assert p.flags.f_contiguous and not p.flags.c_contiguous and not np.shares_memory(p, opt.flat)
        else:
            assert np.shares_memory(p, opt.flat), f"{k} is not a view into the flat vector"
    before = {k: p.copy() for k, p in params.items()}
    grads = {k: rng.standard_normal(p.shape) for k, p in params.items()}
    opt.step(params, grads)
    for k in params:
        assert np.all(params[k] != before[k]), f"some entries of {k} did not move"
        np.testing.assert_allclose(before[k] - params[k], 1e-3 * grads[k] / (np.abs(grads[k]) + 1e-8), rtol=1e-9)
    assert params["W0"].flags.f_contiguous
    for k, g in grads.items():  # the caller's gradients are left as they were
        assert not np.shares_memory(g, opt.grad)


def test_an_array_replaced_after_bind_still_learns():
    """A dict entry replaced by a new array (as a checkpoint load does) is copied in and out."""
    rng = np.random.default_rng(5)
    params = _params(rng, np.float64)
    opt = Adam(params, lr=1e-2)
    opt.bind(params)
    params["W1"] = params["W1"] + 1.0  # a new array, not the view
    new = params["W1"]
    want = new.copy()
    g = {k: np.ones(p.shape) for k, p in params.items()}
    opt.step(params, g)
    assert params["W1"] is new
    np.testing.assert_allclose(new, want - 1e-2, rtol=1e-9, atol=1e-9)


def test_the_optimizer_state_keys_are_those_of_the_checkpoints():
    """state_dict keeps the per-parameter arrays ``m/<key>``, ``v/<key>`` and ``t``, so checkpoints
    written before and after load into each other."""
    rng = np.random.default_rng(6)
    params = _params(rng, np.float64)
    opt = Adam(params)
    opt.bind(params)
    opt.step(params, {k: rng.standard_normal(p.shape) for k, p in params.items()})
    sd = opt.state_dict("adam/")
    assert sorted(sd) == sorted(["adam/t"] + [f"adam/{m}/{k}" for m in ("m", "v") for k in params])
    assert all(sd[f"adam/m/{k}"].shape == p.shape for k, p in params.items())
    p2 = {k: v.copy() for k, v in params.items()}
    opt2 = Adam(p2)
    opt2.load_state_dict(sd, "adam/")
    g = {k: rng.standard_normal(p.shape) for k, p in params.items()}
    opt.step(params, g)
    opt2.step(p2, g)
    for k in params:
        np.testing.assert_array_equal(params[k], p2[k])
