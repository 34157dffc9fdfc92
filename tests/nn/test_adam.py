"""Adam against the textbook update (Kingma & Ba 2015, Algorithm 1), the global gradient clip,
every parameter moving, and the optimiser state through a checkpoint."""
from __future__ import annotations

import numpy as np
import pytest

from wdail_np.nn.mlp import MLP
from wdail_np.nn.optim import Adam, global_norm


def textbook_adam(p, g, m, v, t, lr, b1, b2, eps):
    """One scalar-by-scalar Adam step, written as the paper's Algorithm 1."""
    m = b1 * m + (1 - b1) * g
    v = b2 * v + (1 - b2) * g * g
    m_hat = m / (1 - b1 ** t)
    v_hat = v / (1 - b2 ** t)
    return p - lr * m_hat / (np.sqrt(v_hat) + eps), m, v


def _params(rng, dtype=np.float64):
    p = MLP((5, 7, 3)).init(rng, dtype=dtype)
    p["log_std"] = np.zeros(3, dtype=dtype)
    return p


@pytest.mark.parametrize("max_grad_norm", [None, 0.5])
def test_adam_is_the_textbook_update(max_grad_norm):
    rng = np.random.default_rng(3)
    params = _params(rng)
    ref = {k: v.copy() for k, v in params.items()}
    m = {k: np.zeros_like(v) for k, v in ref.items()}
    v2 = {k: np.zeros_like(v) for k, v in ref.items()}
    lr, b1, b2, eps = 3e-3, 0.9, 0.999, 1e-5
    opt = Adam(params, lr=lr, betas=(b1, b2), eps=eps)
    for t in range(1, 7):
        grads = {k: 3.0 * rng.standard_normal(p.shape) for k, p in params.items()}
        norm = opt.step(params, grads, max_grad_norm=max_grad_norm)
        want_norm = np.sqrt(sum(np.sum(g ** 2) for g in grads.values()))
        assert norm == pytest.approx(want_norm, rel=1e-12)
        scale = min(1.0, max_grad_norm / want_norm) if max_grad_norm else 1.0
        for k in ref:
            ref[k], m[k], v2[k] = textbook_adam(ref[k], scale * grads[k], m[k], v2[k], t, lr, b1, b2, eps)
            np.testing.assert_allclose(params[k], ref[k], rtol=1e-12, atol=1e-14, err_msg=f"{k} after step {t}")
    if max_grad_norm:  # the clip bound: the last step's clipped gradient has norm max_grad_norm
        assert global_norm({k: scale * g for k, g in grads.items()}) == pytest.approx(max_grad_norm, rel=1e-9)


def test_every_parameter_moves_and_the_gradients_are_left_alone():
    rng = np.random.default_rng(4)
    params = _params(rng)
    opt = Adam(params, lr=1e-3)
    before = {k: p.copy() for k, p in params.items()}
    grads = {k: rng.standard_normal(p.shape) for k, p in params.items()}
    kept = {k: g.copy() for k, g in grads.items()}
    opt.step(params, grads)
    for k in params:
        assert np.all(params[k] != before[k]), f"some entries of {k} did not move"
        # the first step of Adam moves every entry by lr · sign(g) (up to eps)
        np.testing.assert_allclose(before[k] - params[k], 1e-3 * grads[k] / (np.abs(grads[k]) + 1e-8), rtol=1e-7)
        np.testing.assert_array_equal(grads[k], kept[k])


def test_float32_parameters_stay_float32():
    rng = np.random.default_rng(7)
    params = _params(rng, np.float32)
    opt = Adam(params, lr=1e-3)
    opt.step(params, {k: rng.standard_normal(p.shape).astype(np.float32) for k, p in params.items()})
    assert all(p.dtype == np.float32 for p in params.values())
    assert all(m.dtype == np.float32 for m in opt.m.values())


def test_a_missing_gradient_is_refused():
    rng = np.random.default_rng(8)
    params = _params(rng)
    opt = Adam(params)
    with pytest.raises(KeyError, match="no gradient for"):
        opt.step(params, {k: np.ones(p.shape) for k, p in params.items() if k != "W1"})


def test_the_optimizer_state_keys_are_those_of_the_checkpoints():
    """state_dict keeps ``t`` and the per-parameter arrays ``m/<key>``, ``v/<key>``; a loaded
    optimiser continues exactly as the saved one."""
    rng = np.random.default_rng(6)
    params = _params(rng)
    opt = Adam(params)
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
