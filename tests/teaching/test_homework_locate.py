"""Where a wrong answer is wrong: mistakes planted on purpose that are NOT in the catalogue
(``mistakes.MISTAKES``) are located to the array, and the layer, they break, with the simple
factor an array is off by when it is one."""
from __future__ import annotations

import numpy as np
import pytest

from wdail_np.teaching.homework import workspace as hw
from wdail_np.teaching.homework.locate import factors, label
from wdail_np.teaching.homework.reference import REFERENCE as R


def _grade(name, fn):
    r = hw.check(name, fn, log=None)
    assert r.status == "fail" and r.mistakes == (), f"planted mistake passes or is catalogued: {r.line()}"
    return r.diagnosis


def _mlp_tanh_prime_of_z(net, dy, cache, need_dx=True):
    """tanh′ written with z inside the MLP's sweep: 1 − z² instead of 1 − tanh² z."""
    grads, dh = {}, dy
    for i, act in reversed(list(enumerate(net.activations()))):
        z = cache.zs[i]
        dz = dh * ((1.0 - z ** 2) if act.name == "tanh" else 1.0)
        grads[f"W{i}"], grads[f"b{i}"] = cache.hs[i].T @ dz, dz.sum(axis=0)
        dh = dz @ cache.layers[i][0][1].T
    return dh, grads


def test_a_wrong_f_prime_inside_the_mlp_is_located_to_its_layers():
    d = _grade("mlp_backward", _mlp_tanh_prime_of_z)
    assert d.startswith("wrong, worst first: ")
    wrong, right = d.split("; right: ")
    for name in ("dx", "grads['W0']", "grads['b0']", "grads['W1']", "grads['b1']"):
        assert name in wrong
    assert right.startswith("grads['W2'], grads['b2']")  # the top layer (identity) is right
    assert "the error enters at layer 1" in d


def test_a_sign_in_one_layer_is_named_alone():
    def fn(net, dy, cache, need_dx=True):
        dx, grads = R["mlp_backward"](net, dy, cache, need_dx)
        return dx, {**grads, "W1": -grads["W1"]}
    d = _grade("mlp_backward", fn)
    assert d.startswith("wrong, worst first: grads['W1'] is −1 × the truth: a sign? (relative error 1.0e+00); right: ")
    assert "grads['W0']" in d.split("right: ")[1] and "dx" in d.split("right: ")[1]


def test_lambda_applied_twice_in_the_critic_loss():
    def fn(net, params, x_e, x_p, x_hat, lam=10.0, wd_loss="wd"):
        loss, parts, grads = R["wgan_gp_loss"](net, params, x_e, x_p, x_hat, lam, wd_loss)
        gp = lam * parts["gp"]  # λ inside the penalty, and again in the loss
        return -parts["w_estimate"] + lam * gp, {**parts, "gp": gp}, grads
    d = _grade("wgan_gp_loss", fn)
    assert "gp is λ (= 10) × the truth: λ applied twice?" in d
    assert "loss: its gp term is λ (= 10) × the truth's: λ applied twice?" in d
    assert "w_estimate" in d.split("right: ")[1]


def test_lambda_squared_in_the_loss_alone_is_found_in_its_term():
    """The parts right, only the loss −L_wd + λ² L_gp: its gp term is λ × the truth's."""
    def fn(net, params, x_e, x_p, x_hat, lam=10.0, wd_loss="wd"):
        loss, parts, grads = R["wgan_gp_loss"](net, params, x_e, x_p, x_hat, lam, wd_loss)
        return -parts["w_estimate"] + lam * lam * parts["gp"], parts, grads
    d = _grade("wgan_gp_loss", fn)
    assert d.startswith("wrong, worst first: loss: its gp term is λ (= 10) × the truth's: λ applied twice?")
    def shifted(net, params, x_e, x_p, x_hat, lam=10.0, wd_loss="wd"):  # no term to blame: only the error
        loss, parts, grads = R["wgan_gp_loss"](net, params, x_e, x_p, x_hat, lam, wd_loss)
        return loss + 0.3, parts, grads
    assert _grade("wgan_gp_loss", shifted).startswith("wrong, worst first: loss: relative error ")


@pytest.mark.parametrize("name, fn, says", [
    ("gradient_penalty", lambda g, lam=1.0: (lam * R["gradient_penalty"](g, lam)[0], R["gradient_penalty"](g, lam)[1]),
     "P is λ (= 10) × the truth: λ applied twice?"),
    ("gradient_penalty", lambda g, lam=1.0: (R["gradient_penalty"](g, lam)[0], 2.0 * R["gradient_penalty"](g, lam)[1]),
     "dg is 2 × the truth: a factor 2 too many"),
    ("linear_backward", lambda dz, cache: (R["linear_backward"](dz, cache)[0],
                                           {**R["linear_backward"](dz, cache)[1],
                                            "W": 0.5 * R["linear_backward"](dz, cache)[1]["W"]}),
     "grads['W'] is ½ × the truth: a factor 2 missing?"),
    ("linear_backward", lambda dz, cache: (3.0 * R["linear_backward"](dz, cache)[0], R["linear_backward"](dz, cache)[1]),
     "dx is 3 × the truth: a constant factor"),
    ("tanh_backward", lambda dy, cache: (np.zeros_like(dy), {}), "dz is 0 × the truth: not computed"),
    ("clipped_surrogate", lambda r, a, c: (R["clipped_surrogate"](r, a, c)[0],
                                           R["clipped_surrogate"](r, a, c)[1] / r.size),
     "dratio is 1/N (N = 14) × the truth: a mean where a sum belongs"),
])
def test_simple_factors_are_named(name, fn, says):
    assert says in _grade(name, fn)


def test_labels_and_factors():
    assert [label(k) for k in ("dW1", "db0", "dW", "dx", "dlog_std", "loss")] == [
        "grads['W1']", "grads['b0']", "grads['W']", "dx", "dlog_std", "loss"]
    import inspect
    sig = inspect.signature(R["gradient_penalty"])
    written = [f[1] for f in factors(sig, (np.zeros((7, 5)), 10.0), {})]
    assert "N = 7" in written and "λ (= 10)" in written and "1/λ (= 0.1)" in written and "−1" in written
