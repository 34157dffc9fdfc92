"""The numerical core against finite differences and closed forms (float64, tanh, random
non-trivial parameters: a zero initialisation could hide a wrong backward pass)."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from wdail_np.checks import nn as checks
from wdail_np.experiments.gradchecks import gradcheck_main
from wdail_np.nn import distributions as dist
from wdail_np.checks.gradcheck import TOLERANCE, check_gradients, numerical_gradient, numerical_vjp, rel_error
from wdail_np.nn.layers import ACTIVATIONS, activation_backward, activation_forward, linear_backward, linear_forward
from wdail_np.nn.losses import bce_with_logits, mse_loss
from wdail_np.nn.mlp import MLP, orthogonal
from wdail_np.rl.normalizers import ObsNormalizer, RunningMeanStd
from wdail_np.nn.optim import Adam, clip_grad_norm, global_norm, linear_schedule

ROOT = Path(__file__).resolve().parents[2]
SEEDS = [0, 1, 2]


def rng_for(*key) -> np.random.Generator:
    return np.random.default_rng(list(key))


def mlp_loss_and_grads(net: MLP, params: dict, x: np.ndarray, dout: np.ndarray):
    """L = Σ y ⊙ dout, so dL/dy = dout: the backward pass is exactly a vector-Jacobian product."""
    y, cache = net.forward(params, x)
    dx, grads = net.backward(dout, cache)
    loss = lambda: float(np.sum(net.forward(params, x)[0] * dout))
    return loss, dx, grads


# --------------------------------------------------------------------------------------------
# Linear layer and activations
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("seed", SEEDS)
def test_linear_backward_matches_finite_differences(seed):
    rng = rng_for(1, seed)
    n, d_in, d_out = 5, 4, 3
    x = rng.standard_normal((n, d_in))
    p = {"W": rng.standard_normal((d_in, d_out)), "b": rng.standard_normal(d_out)}
    dz = rng.standard_normal((n, d_out))
    z, cache = linear_forward(x, p["W"], p["b"])
    np.testing.assert_allclose(z, x @ p["W"] + p["b"], rtol=1e-14)
    dx, grads = linear_backward(dz, cache)
    assert set(grads) == set(p)
    f = lambda: linear_forward(x, p["W"], p["b"])[0]
    for k in p:
        assert grads[k].shape == p[k].shape
        err = rel_error(grads[k], numerical_vjp(f, p[k], dz))
        assert err <= TOLERANCE, f"d{k}: {err:.2e}"
    err = rel_error(dx, numerical_vjp(f, x, dz))
    assert err <= TOLERANCE, f"dx: {err:.2e}"


def test_linear_backward_rejects_wrong_upstream_shape():
    rng = rng_for(2)
    x, W, b = rng.standard_normal((5, 4)), rng.standard_normal((4, 1)), rng.standard_normal(1)
    _, cache = linear_forward(x, W, b)
    with pytest.raises(AssertionError):
        linear_backward(rng.standard_normal(5), cache)  # (N,) where (N, 1) is meant


def _activation_input(name: str, rng: np.random.Generator) -> np.ndarray:
    z = 1.5 * rng.standard_normal((6, 3))
    if name == "relu":  # f' is undefined at the kink 0: keep finite differences away from it
        z = np.where(np.abs(z) < 0.1, 0.5, z)
    return z


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("name", sorted(ACTIVATIONS))
def test_activation_first_derivative(name, seed):
    rng = rng_for(3, seed)
    act = ACTIVATIONS[name]
    z = _activation_input(name, rng)
    dy = rng.standard_normal(z.shape)
    y, cache = activation_forward(z, name)
    np.testing.assert_array_equal(y, act.f(z))
    dz, grads = activation_backward(dy, cache)
    assert grads == {}
    err = rel_error(dz, numerical_vjp(lambda: act.f(z), z, dy))
    assert err <= TOLERANCE, f"{name} f': {err:.2e}"


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("name", sorted(ACTIVATIONS))
def test_activation_second_derivative(name, seed):
    """f'' against the numerical derivative of f' (the gradient penalty needs f'')."""
    rng = rng_for(4, seed)
    act = ACTIVATIONS[name]
    z = _activation_input(name, rng)
    dy = rng.standard_normal(z.shape)
    err = rel_error(act.d2f(z) * dy, numerical_vjp(lambda: act.df(z), z, dy))
    assert err <= TOLERANCE, f"{name} f'': {err:.2e}"


def test_smooth_activations_have_nonzero_second_derivative():
    """tanh and sigmoid must really curve (a d2f returning zeros would pass the check above only
    for relu and identity, whose f'' is zero)."""
    z = np.linspace(-2, 2, 9) + 0.05
    for name in ("tanh", "sigmoid"):
        assert np.max(np.abs(ACTIVATIONS[name].d2f(z))) > 0.05  # max |σ''| ≈ 0.096


def test_activation_closed_forms():
    z = np.linspace(-4, 4, 17)
    s = 1.0 / (1.0 + np.exp(-z))
    np.testing.assert_allclose(ACTIVATIONS["sigmoid"].f(z), s, rtol=1e-14)
    np.testing.assert_allclose(ACTIVATIONS["tanh"].df(z), 1 / np.cosh(z) ** 2, rtol=1e-12)
    np.testing.assert_allclose(ACTIVATIONS["tanh"].d2f(z), -2 * np.tanh(z) / np.cosh(z) ** 2, rtol=1e-12, atol=1e-15)
    with np.errstate(over="raise", divide="raise", invalid="raise"):
        big = ACTIVATIONS["sigmoid"].f(np.array([-1e3, 1e3]))
    np.testing.assert_array_equal(big, [0.0, 1.0])


# --------------------------------------------------------------------------------------------
# Losses
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("seed", SEEDS)
def test_mse_value_and_gradient(seed):
    rng = rng_for(5, seed)
    pred, target = rng.standard_normal((7, 2)), rng.standard_normal((7, 2))
    loss, dpred = mse_loss(pred, target)
    assert loss == pytest.approx(np.mean((pred - target) ** 2), rel=1e-14)
    err = rel_error(dpred, numerical_gradient(lambda: mse_loss(pred, target)[0], pred))
    assert err <= TOLERANCE, f"mse: {err:.2e}"


@pytest.mark.parametrize("seed", SEEDS)
def test_bce_with_logits_value_and_gradient(seed):
    rng = rng_for(6, seed)
    logits = 3.0 * rng.standard_normal(9)
    labels = (rng.random(9) < 0.5).astype(np.float64)
    loss, dlogits = bce_with_logits(logits, labels)
    s = 1.0 / (1.0 + np.exp(-logits))
    naive = -np.mean(labels * np.log(s) + (1 - labels) * np.log(1 - s))
    assert loss == pytest.approx(naive, rel=1e-12)
    err = rel_error(dlogits, numerical_gradient(lambda: bce_with_logits(logits, labels)[0], logits))
    assert err <= TOLERANCE, f"bce: {err:.2e}"


def test_bce_with_logits_soft_labels_gradient():
    rng = rng_for(7)
    logits, labels = 2.0 * rng.standard_normal((4, 3)), rng.random((4, 3))
    _, dlogits = bce_with_logits(logits, labels)
    err = rel_error(dlogits, numerical_gradient(lambda: bce_with_logits(logits, labels)[0], logits))
    assert err <= TOLERANCE


@pytest.mark.filterwarnings("error")
def test_bce_with_logits_is_stable_at_huge_logits():
    """|logit| = 1e3: the naive log(σ(z)) overflows in e^{-z}; the stable form must not.

    Overflow, division by zero and invalid operations raise; underflow is allowed, because
    e^{-1000} rounding to 0 is the exact double-precision answer.
    """
    logits = np.array([1e3, -1e3, 1e3, -1e3])
    labels = np.array([1.0, 0.0, 0.0, 1.0])
    with np.errstate(over="raise", divide="raise", invalid="raise"):
        loss, dlogits = bce_with_logits(logits, labels)
    # per sample: right and confident -> 0; wrong and confident -> |z| = 1000
    assert np.isfinite(loss) and loss == pytest.approx(500.0, rel=1e-12)
    np.testing.assert_allclose(dlogits, [0.0, 0.0, 0.25, -0.25], atol=1e-15)
    with np.errstate(over="raise", divide="raise", invalid="raise"):
        loss, dlogits = bce_with_logits(np.array([1e300, -1e300]), np.array([0.0, 1.0]))
    assert np.isfinite(loss) and np.all(np.isfinite(dlogits))


# --------------------------------------------------------------------------------------------
# Diagonal Gaussian
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("seed", SEEDS)
def test_gaussian_log_prob_closed_form(seed):
    """Against the density of a multivariate normal with covariance diag(σ²), written out."""
    rng = rng_for(8, seed)
    n, a_dim = 6, 3
    mean, log_std = rng.standard_normal((n, a_dim)), 0.5 * rng.standard_normal(a_dim)
    a = dist.gaussian_sample(mean, log_std, rng)
    cov = np.diag(np.exp(2 * log_std))
    diff = a - mean
    maha = np.einsum("ni,ij,nj->n", diff, np.linalg.inv(cov), diff)
    ref = -0.5 * maha - 0.5 * np.log(np.linalg.det(2 * np.pi * cov))
    np.testing.assert_allclose(dist.gaussian_log_prob(a, mean, log_std), ref, rtol=1e-12)
    # and as a product of 1-D densities
    sigma = np.exp(log_std)
    dens = np.prod(np.exp(-diff ** 2 / (2 * sigma ** 2)) / (sigma * np.sqrt(2 * np.pi)), axis=1)
    np.testing.assert_allclose(dist.gaussian_log_prob(a, mean, log_std), np.log(dens), rtol=1e-12)


@pytest.mark.parametrize("seed", SEEDS)
def test_gaussian_log_prob_gradients(seed):
    rng = rng_for(9, seed)
    mean, log_std = rng.standard_normal((6, 3)), 0.5 * rng.standard_normal(3)
    a = dist.gaussian_sample(mean, log_std, rng)
    dlogp = rng.standard_normal(6)
    dmean, dlog_std = dist.gaussian_log_prob_backward(dlogp, a, mean, log_std)
    f = lambda: dist.gaussian_log_prob(a, mean, log_std)
    assert rel_error(dmean, numerical_vjp(f, mean, dlogp)) <= TOLERANCE
    assert rel_error(dlog_std, numerical_vjp(f, log_std, dlogp)) <= TOLERANCE


def test_gaussian_entropy_value_and_gradient():
    rng = rng_for(10)
    log_std = 0.5 * rng.standard_normal(4)
    cov = np.diag(np.exp(2 * log_std))
    ref = 0.5 * np.log(np.linalg.det(2 * np.pi * np.e * cov))
    assert dist.gaussian_entropy(log_std) == pytest.approx(ref, rel=1e-12)
    dH = 0.7
    g = dist.gaussian_entropy_backward(dH, log_std)
    num = numerical_gradient(lambda: dH * dist.gaussian_entropy(log_std), log_std)
    assert rel_error(g, num) <= TOLERANCE


def test_gaussian_sample_moments_and_entropy_by_monte_carlo():
    rng = rng_for(11)
    mean = np.array([[0.5, -1.0, 2.0]])
    log_std = np.array([-0.5, 0.0, 0.3])
    a = dist.gaussian_sample(np.repeat(mean, 100_000, axis=0), log_std, rng)
    np.testing.assert_allclose(a.mean(axis=0), mean[0], atol=0.02)
    np.testing.assert_allclose(a.std(axis=0), np.exp(log_std), rtol=0.02)
    mc_entropy = -np.mean(dist.gaussian_log_prob(a, np.repeat(mean, len(a), axis=0), log_std))
    assert mc_entropy == pytest.approx(dist.gaussian_entropy(log_std), abs=0.02)


# --------------------------------------------------------------------------------------------
# MLP
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("sizes", [(3, 2), (4, 7, 2), (4, 7, 5, 2), (2, 6, 5, 4, 1)])
@pytest.mark.parametrize("out_activation", ["identity", "tanh"])
def test_mlp_tanh_gradients_params_and_input(sizes, out_activation):
    rng = rng_for(12, len(sizes))
    net = MLP(sizes, activation="tanh", out_activation=out_activation)
    params = checks.random_params(net, rng)
    x = rng.standard_normal((6, sizes[0]))
    dout = rng.standard_normal((6, sizes[-1]))
    loss, dx, grads = mlp_loss_and_grads(net, params, x, dout)
    assert set(grads) == set(params)
    errs = check_gradients(loss, params, grads)
    errs["x"] = rel_error(dx, numerical_gradient(loss, x))
    worst = max(errs, key=errs.get)
    assert errs[worst] <= TOLERANCE, f"{worst}: {errs[worst]:.2e} ({errs})"


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
@pytest.mark.parametrize("activation", sorted(ACTIVATIONS))
def test_mlp_predict_equals_the_composed_forward_bit_for_bit(activation, dtype):
    """``predict`` (one fused loop, no caches) gives exactly the bytes of ``forward`` (the layers'
    functions composed), so rollouts act on the same numbers as training sees."""
    rng = rng_for(13)
    net = MLP((3, 8, 8, 2), activation=activation, out_activation="tanh")
    params = {k: v.astype(dtype) for k, v in checks.random_params(net, rng).items()}
    x = rng.standard_normal((5, 3)).astype(dtype)
    y = net.predict(params, x)
    assert y.dtype == dtype
    assert y.tobytes() == net.forward(params, x)[0].tobytes()


def test_mlp_is_its_layers_composed():
    """forward/backward are linear_forward/activation_forward and their backward functions in
    sequence: the same numbers as calling chapter 1's functions by hand, layer by layer."""
    rng = rng_for(16)
    net = MLP((4, 6, 5, 2), activation="tanh")
    params = checks.random_params(net, rng)
    x, dout = rng.standard_normal((7, 4)), rng.standard_normal((7, 2))
    h, caches = x, []
    for i, name in enumerate([a.name for a in net.activations()]):
        z, lc = linear_forward(h, params[f"W{i}"], params[f"b{i}"])
        h, ac = activation_forward(z, name)
        caches.append((lc, ac))
    y, cache = net.forward(params, x)
    np.testing.assert_array_equal(y, h)
    dh, grads = dout, {}
    for i in reversed(range(net.num_layers)):
        dz, _ = activation_backward(dh, caches[i][1])
        dh, g = linear_backward(dz, caches[i][0])
        grads[f"W{i}"], grads[f"b{i}"] = g["W"], g["b"]
    dx, net_grads = net.backward(dout, cache)
    np.testing.assert_array_equal(dx, dh)
    for k in params:
        np.testing.assert_array_equal(net_grads[k], grads[k])
    assert net.backward(dout, cache, need_dx=False)[0] is None


def test_mlp_rejects_bad_architecture():
    with pytest.raises(ValueError):
        MLP((3,))
    with pytest.raises(ValueError):
        MLP((3, 4), activation="swish")
    with pytest.raises(ValueError):
        MLP((3, 4)).init(rng_for(0), init="zeros")


def test_mlp_honours_float32():
    rng = rng_for(14)
    net = MLP((3, 8, 2))
    for init in ("orthogonal", "uniform"):
        params = net.init(rng, init=init, dtype=np.float32)
        assert all(p.dtype == np.float32 for p in params.values()), init
        x = rng.standard_normal((4, 3)).astype(np.float32)
        y, cache = net.forward(params, x)
        assert y.dtype == np.float32
        dx, grads = net.backward(np.ones_like(y), cache)
        assert dx.dtype == np.float32 and all(g.dtype == np.float32 for g in grads.values())
    assert all(p.dtype == np.float64 for p in net.init(rng).values())  # default float64


# --------------------------------------------------------------------------------------------
# The gradient checker itself must be able to fail
# --------------------------------------------------------------------------------------------
def test_check_gradients_flags_a_wrong_gradient():
    rng = rng_for(15)
    net = MLP((4, 7, 5, 2))
    params = checks.random_params(net, rng)
    x, dout = rng.standard_normal((6, 4)), rng.standard_normal((6, 2))
    loss, _, grads = mlp_loss_and_grads(net, params, x, dout)
    assert max(check_gradients(loss, params, grads).values()) <= TOLERANCE
    # 1) a 1 % error in a single element
    bad = {k: g.copy() for k, g in grads.items()}
    bad["W1"][0, 0] *= 1.01
    bad["W1"][0, 0] += 1e-3
    errs = check_gradients(loss, params, bad)
    assert errs["W1"] > TOLERANCE
    assert all(errs[k] <= TOLERANCE for k in errs if k != "W1")
    # 2) the classic mistake: forgetting f'(z) in the hidden layers
    y, (hs, zs, _) = net.forward(params, x)
    dh, wrong = dout, {}
    for i in reversed(range(net.num_layers)):
        wrong[f"W{i}"], wrong[f"b{i}"] = hs[i].T @ dh, dh.sum(axis=0)
        dh = dh @ params[f"W{i}"].T
    errs = check_gradients(loss, params, wrong)
    assert errs["W0"] > 1e-2 and errs["b0"] > 1e-2
    # 3) a transposed weight gradient of a square layer
    sq = MLP((3, 3))
    p = checks.random_params(sq, rng)
    xs, ds = rng.standard_normal((4, 3)), rng.standard_normal((4, 3))
    loss_sq, _, g = mlp_loss_and_grads(sq, p, xs, ds)
    assert check_gradients(loss_sq, p, {"W0": g["W0"].T})["W0"] > 1e-2


def test_rel_error_basics():
    a = np.array([1.0, -2.0, 3.0])
    assert rel_error(a, a) == 0.0
    assert rel_error(a, -a) == pytest.approx(1.0)
    assert rel_error(np.zeros(3), np.zeros(3)) == 0.0
    assert rel_error(a, a * (1 + 1e-3)) > TOLERANCE
    with pytest.raises(AssertionError):
        rel_error(np.zeros((3, 1)), np.zeros(3))


def test_numerical_gradient_restores_input_and_is_exact_for_quadratic():
    rng = rng_for(16)
    A = rng.standard_normal((3, 3))
    x = rng.standard_normal(3)
    x0 = x.copy()
    g = numerical_gradient(lambda: float(x @ A @ x), x)
    np.testing.assert_array_equal(x, x0)
    np.testing.assert_allclose(g, (A + A.T) @ x, rtol=1e-7)


def test_gradcheck_main_fails_when_a_check_fails(capsys):
    assert gradcheck_main(checks=[("good", lambda rng: {"p": 1e-10})]) == 0
    assert gradcheck_main(checks=[("good", lambda rng: {"p": 1e-10}), ("bad", lambda rng: {"q": 3e-2})]) == 1
    out = capsys.readouterr().out
    assert "FAIL" in out and "1 failed" in out


@pytest.mark.slow
def test_gradcheck_cli_exits_zero():
    proc = subprocess.run([sys.executable, "-m", "wdail_np", "gradcheck"], cwd=ROOT,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert " 0 failed" in proc.stdout and "FAIL" not in proc.stdout
    for line in proc.stdout.splitlines():
        if line.rstrip().endswith("pass"):
            assert float(line.split()[-2]) <= TOLERANCE, line


def test_core_gradcheck_rows_all_pass():
    """The registered core checks (the CLI's table) in-process, without later components."""
    rows = []
    for i, (name, fn) in enumerate(checks.CHECKS):
        rows += [(name, k, e) for k, e in fn(np.random.default_rng([0, i])).items()]
    assert {"linear", "activations", "mse_loss", "bce_with_logits"} <= {r[0] for r in rows}
    assert max(r[2] for r in rows) <= TOLERANCE, max(rows, key=lambda r: r[2])


# --------------------------------------------------------------------------------------------
# Optimiser, clipping, schedule
# --------------------------------------------------------------------------------------------
def _net_and_grads(seed=17):
    rng = rng_for(seed)
    net = MLP((3, 8, 8, 2))
    params = checks.random_params(net, rng)
    x, dout = rng.standard_normal((10, 3)), rng.standard_normal((10, 2))
    _, _, grads = mlp_loss_and_grads(net, params, x, dout)
    return net, params, grads, rng


def test_adam_one_step_changes_every_parameter():
    _, params, grads, _ = _net_and_grads()
    before = {k: p.copy() for k, p in params.items()}
    opt = Adam(params, lr=1e-3)
    opt.step(params, grads)
    for k in params:
        assert not np.array_equal(params[k], before[k]), f"{k} did not move"
        assert np.all(params[k] != before[k]), f"some entries of {k} did not move"
        # the first bias-corrected Adam step is lr · g / (|g| + eps) ≈ lr · sign(g)
        np.testing.assert_allclose(before[k] - params[k], 1e-3 * grads[k] / (np.abs(grads[k]) + 1e-8),
                                   rtol=1e-9, atol=1e-15)


def test_adam_matches_textbook_formula():
    _, params, _, rng = _net_and_grads(18)
    ref = {k: p.copy() for k, p in params.items()}
    lr, b1, b2, eps = 3e-3, 0.8, 0.95, 1e-5
    opt = Adam(params, lr=lr, betas=(b1, b2), eps=eps)
    m = {k: np.zeros_like(p) for k, p in ref.items()}
    v = {k: np.zeros_like(p) for k, p in ref.items()}
    for t in range(1, 6):
        g = {k: rng.standard_normal(p.shape) for k, p in ref.items()}
        opt.step(params, g)
        for k in ref:
            m[k] = b1 * m[k] + (1 - b1) * g[k]
            v[k] = b2 * v[k] + (1 - b2) * g[k] ** 2
            m_hat, v_hat = m[k] / (1 - b1 ** t), v[k] / (1 - b2 ** t)
            ref[k] -= lr * m_hat / (np.sqrt(v_hat) + eps)
    for k in ref:
        np.testing.assert_allclose(params[k], ref[k], rtol=1e-12, atol=1e-14)


def test_adam_state_dict_round_trip_through_npz(tmp_path):
    _, params, _, rng = _net_and_grads(19)
    grad_seq = [{k: rng.standard_normal(p.shape) for k, p in params.items()} for _ in range(6)]
    opt = Adam(params, lr=1e-2, eps=1e-5)
    for g in grad_seq[:3]:
        opt.step(params, g)
    path = tmp_path / "ckpt.npz"
    np.savez(path, **{f"params/{k}": p for k, p in params.items()}, **opt.state_dict("adam/"))
    for g in grad_seq[3:]:
        opt.step(params, g)

    with np.load(path, allow_pickle=False) as f:
        state = dict(f)
    params2 = {k: state[f"params/{k}"] for k in params}
    opt2 = Adam(params2, lr=1e-2, eps=1e-5)
    opt2.load_state_dict(state, "adam/")
    assert opt2.t == 3
    for g in grad_seq[3:]:
        opt2.step(params2, g)
    for k in params:
        np.testing.assert_array_equal(params2[k], params[k])
        np.testing.assert_array_equal(opt2.m[k], opt.m[k])
        np.testing.assert_array_equal(opt2.v[k], opt.v[k])


@pytest.mark.parametrize("max_norm", [0.5, 1.0, 3.0])
def test_clip_grad_norm_gives_requested_global_norm(max_norm):
    _, _, grads, _ = _net_and_grads(20)
    grads = {k: 10.0 * g for k, g in grads.items()}
    norm_before = global_norm(grads)
    direction = {k: g / norm_before for k, g in grads.items()}
    assert norm_before > max_norm
    assert clip_grad_norm(grads, max_norm) == pytest.approx(norm_before)
    assert global_norm(grads) == pytest.approx(max_norm, rel=1e-9)
    for k in grads:  # direction unchanged
        np.testing.assert_allclose(grads[k] / max_norm, direction[k], rtol=1e-9)


def test_clip_grad_norm_leaves_small_gradients_alone():
    _, _, grads, _ = _net_and_grads(21)
    before = {k: g.copy() for k, g in grads.items()}
    clip_grad_norm(grads, 2.0 * global_norm(grads))
    for k in grads:
        np.testing.assert_array_equal(grads[k], before[k])


def test_linear_schedule_endpoints():
    assert linear_schedule(3e-4, 0.0) == 3e-4
    assert linear_schedule(3e-4, 1.0) == 0.0
    assert linear_schedule(3e-4, 0.5) == pytest.approx(1.5e-4)
    assert linear_schedule(1.0, 0.25, final=0.2) == pytest.approx(0.8)
    assert linear_schedule(3e-4, -1.0) == 3e-4 and linear_schedule(3e-4, 2.0) == 0.0


# --------------------------------------------------------------------------------------------
# Initialisation
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("shape", [(5, 5), (8, 3), (3, 8), (64, 64)])
@pytest.mark.parametrize("gain", [1.0, np.sqrt(2.0), 0.01])
def test_orthogonal_init_is_orthogonal_with_gain(shape, gain):
    W = orthogonal(shape, gain, rng_for(22, *shape))
    assert W.shape == shape
    rows, cols = shape
    gram = W.T @ W if rows >= cols else W @ W.T  # orthonormal columns (tall) or rows (wide)
    np.testing.assert_allclose(gram, gain ** 2 * np.eye(min(shape)), atol=1e-12 * max(1.0, gain ** 2))


def test_mlp_init_gains_per_layer():
    net = MLP((5, 16, 16, 3))
    params = net.init(rng_for(23), hidden_gain=np.sqrt(2.0), out_gain=0.01)
    for i, gain in enumerate([np.sqrt(2.0), np.sqrt(2.0), 0.01]):
        W = params[f"W{i}"]
        gram = W.T @ W if W.shape[0] >= W.shape[1] else W @ W.T
        np.testing.assert_allclose(gram, gain ** 2 * np.eye(min(W.shape)), atol=1e-12)
        np.testing.assert_array_equal(params[f"b{i}"], 0.0)


def test_uniform_init_fan_in_bounds():
    net = MLP((50, 40, 2))
    params = net.init(rng_for(24), init="uniform")
    for i, fan_in in enumerate(net.sizes[:-1]):
        for k in (f"W{i}", f"b{i}"):
            bound = 1.0 / np.sqrt(fan_in)
            assert np.all(np.abs(params[k]) <= bound)
            assert np.max(np.abs(params[k])) > 0.5 * bound  # really spread, not zeros


def test_init_is_reproducible_from_the_generator():
    net = MLP((4, 8, 2))
    a, b = net.init(rng_for(25)), net.init(rng_for(25))
    c = net.init(rng_for(26))
    assert all(np.array_equal(a[k], b[k]) for k in a)
    assert not np.array_equal(a["W0"], c["W0"])


# --------------------------------------------------------------------------------------------
# Running statistics
# --------------------------------------------------------------------------------------------
def test_running_mean_std_batches_equal_numpy_moments():
    rng = rng_for(27)
    batches = [rng.normal(3.0, 2.0, (n, 4)) for n in (1, 7, 64, 3, 200)]
    data = np.concatenate(batches)
    rms = RunningMeanStd((4,), count_init=0.0)
    for b in batches:
        rms.update(b)
    assert rms.count == len(data)
    np.testing.assert_allclose(rms.mean, data.mean(axis=0), rtol=1e-12)
    np.testing.assert_allclose(rms.var, data.var(axis=0), rtol=1e-12)
    # one sample at a time gives the same as one batch
    one = RunningMeanStd((4,), count_init=0.0)
    for row in data:
        one.update(row)
    np.testing.assert_allclose(one.mean, rms.mean, rtol=1e-10)
    np.testing.assert_allclose(one.var, rms.var, rtol=1e-10)
    # the default epsilon prior (mean 0, var 1, weight 1e-4) is negligible after a few samples
    default = RunningMeanStd((4,))
    for b in batches:
        default.update(b)
    np.testing.assert_allclose(default.mean, data.mean(axis=0), rtol=1e-5)
    np.testing.assert_allclose(default.var, data.var(axis=0), rtol=1e-5)


def test_a_batch_weighed_as_count_samples_equals_it_repeated():
    """``update(x, count=k·len(x))`` merges x as if every row came k times (the expert's share of
    ``--obs-norm frozen_expert``), before and after other batches."""
    rng = rng_for(28)
    first, x, last = rng.normal(1.0, 2.0, (30, 3)), rng.normal(-2.0, 0.5, (8, 3)), rng.normal(0.0, 1.0, (5, 3))
    weighed, repeated = RunningMeanStd((3,), count_init=0.0), RunningMeanStd((3,), count_init=0.0)
    weighed.update(first), repeated.update(first)
    weighed.update(x, count=3 * len(x)), repeated.update(np.repeat(x, 3, axis=0))
    weighed.update(last), repeated.update(last)
    assert weighed.count == repeated.count == 30 + 24 + 5
    np.testing.assert_allclose(weighed.mean, repeated.mean, rtol=1e-12)
    np.testing.assert_allclose(weighed.var, repeated.var, rtol=1e-12)
    frozen = ObsNormalizer(3)
    frozen.frozen = True
    frozen.update(x, count=100)  # a frozen normaliser takes nothing in, weighed or not
    assert frozen.rms.count == 1e-4 and np.all(frozen.rms.mean == 0)


@pytest.mark.parametrize("name", sorted(ACTIVATIONS))
def test_df_from_output_matches_df(name):
    """MLP.backward reads f'(z) from the output y = f(z); it must equal f'(z) itself."""
    act = ACTIVATIONS[name]
    z = np.random.default_rng(0).standard_normal((5, 4)) * 2
    np.testing.assert_allclose(act.df_y(act.f(z)), act.df(z), rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(act.d2f_y(act.f(z)), act.d2f(z), rtol=1e-12, atol=1e-15)


def test_adam_step_with_max_grad_norm_equals_clip_then_step():
    from wdail_np.nn.optim import Adam, clip_grad_norm
    rng = np.random.default_rng(5)
    p1 = {"a": rng.standard_normal((3, 4)), "b": rng.standard_normal(4)}
    p2 = {k: v.copy() for k, v in p1.items()}
    g = {"a": 10 * rng.standard_normal((3, 4)), "b": 10 * rng.standard_normal(4)}
    o1, o2 = Adam(p1, lr=0.1), Adam(p2, lr=0.1)
    for _ in range(3):
        g2 = {k: v.copy() for k, v in g.items()}
        n2 = clip_grad_norm(g2, 0.5)
        o2.step(p2, g2)
        n1 = o1.step(p1, {k: v.copy() for k, v in g.items()}, max_grad_norm=0.5)
        assert n1 == pytest.approx(n2)
        for k in p1:
            np.testing.assert_allclose(p1[k], p2[k], rtol=1e-12)
