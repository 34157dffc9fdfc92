"""The critic: input gradients, the hand-written double backprop, the losses and the update.

Every gradient test runs in float64 with tanh at random non-trivial parameters
(``checks.random_params``) and asserts a relative error ≤ ``gradcheck.TOLERANCE`` (1e-6).
"""
import numpy as np
import pytest

from wdail_np.checks.nn import random_params
from wdail_np.imitation.adversary_losses import gail_loss, wgan_gp_loss
from wdail_np.imitation.critic import Critic, Discriminator, interpolate, pair_batches, sample_rows
from wdail_np.imitation.double_backprop import gradient_penalty, input_gradient, input_gradient_backward
from wdail_np.checks.gradcheck import TOLERANCE, check_gradients, numerical_gradient, rel_error
from wdail_np.nn.mlp import MLP
from wdail_np.teaching.toy import sample_gaussian, train_steps, wasserstein1_1d
from wdail_np.teaching.homework.mistakes import without_second_derivative

ARCHS = [(5, 8, 6, 1), (3, 9, 1), (4, 6, 5, 4, 1)]


def setup(seed, sizes=(5, 8, 6, 1), activation="tanh", n=7):
    rng = np.random.default_rng(seed)
    net = MLP(sizes, activation=activation)
    params = random_params(net, rng)
    x = rng.standard_normal((n, sizes[0]))
    return rng, net, params, x


def penalty(net, params, x, lam=10.0):
    return gradient_penalty(input_gradient(net, params, x)[0], lam)[0]


def penalty_grads(net, params, x, lam=10.0, **kw):
    g, cache = input_gradient(net, params, x)
    return input_gradient_backward(gradient_penalty(g, lam)[1], cache, **kw)


def assert_all_close(errs, tol=TOLERANCE):
    worst = max(errs, key=errs.get)
    assert errs[worst] <= tol, f"worst {worst}: {errs[worst]:.2e} > {tol:.0e}; all: {errs}"


# --------------------------------------------------------------------------------------------
# Gradients against finite differences
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("sizes", ARCHS)
def test_input_gradient_matches_finite_differences(sizes):
    _, net, params, x = setup(0, sizes)
    g, cache = input_gradient(net, params, x)
    assert g.shape == x.shape
    num = numerical_gradient(lambda: float(np.sum(net.forward(params, x)[0])), x)
    assert rel_error(g, num) <= TOLERANCE
    np.testing.assert_allclose(cache.D, net.predict(params, x)[:, 0])


@pytest.mark.parametrize("sizes", ARCHS)
def test_penalty_gradient_every_parameter(sizes):
    _, net, params, x = setup(1, sizes)
    dx, grads = penalty_grads(net, params, x)
    assert set(grads) == set(params)
    f = lambda: penalty(net, params, x)
    assert_all_close(check_gradients(f, params, grads))
    assert rel_error(dx, numerical_gradient(f, x)) <= TOLERANCE
    # the gradient is not trivially zero: every array but the output bias takes part
    for k, g in grads.items():
        if k != f"b{net.num_layers - 1}":
            assert np.linalg.norm(g) > 1e-3, k


def test_full_critic_loss_every_parameter():
    rng, net, params, x_e = setup(2, n=6)
    x_p = rng.standard_normal((9, 5)) + 0.5  # N_π ≠ N_E
    x_hat, _ = interpolate(*pair_batches(x_e, x_p, rng), rng)
    loss, parts, grads = wgan_gp_loss(net, params, x_e, x_p, x_hat, lam=10.0)
    f = lambda: wgan_gp_loss(net, params, x_e, x_p, x_hat, 10.0)[0]
    last = f"b{net.num_layers - 1}"
    assert_all_close(check_gradients(f, {k: x for k, x in params.items() if k != last},
                                     {k: v for k, v in grads.items() if k != last}))
    # D + c leaves the loss unchanged, so the output bias has gradient exactly 0
    assert np.max(np.abs(grads[last])) < 1e-14
    assert np.max(np.abs(numerical_gradient(f, params[last]))) < 1e-8
    assert loss == pytest.approx(-parts["w_estimate"] + 10.0 * parts["gp"])
    D = net.predict(params, np.concatenate([x_e, x_p]))[:, 0]
    assert parts["w_estimate"] == pytest.approx(D[:6].mean() - D[6:].mean())  # expert − policy


@pytest.mark.parametrize("lam", [0.0, 10.0])
def test_gail_loss_every_parameter(lam):
    rng, net, params, x_e = setup(3, n=6)
    x_p = rng.standard_normal((8, 5)) - 0.5
    x_hat, _ = interpolate(*pair_batches(x_e, x_p, rng), rng)
    _, parts, grads = gail_loss(net, params, x_e, x_p, x_hat, lam)
    assert_all_close(check_gradients(lambda: gail_loss(net, params, x_e, x_p, x_hat, lam)[0], params, grads))
    assert (parts["gp"] > 0) == (lam > 0)


@pytest.mark.parametrize("sizes", ARCHS)
def test_second_order_identity(sizes):
    """vᵀ ∂g/∂θ = d/dε [∂/∂θ Σ_n D(x_n + ε v_n)] at ε = 0, the right side by central
    differences of first-order gradients from the ordinary ``MLP.backward``."""
    rng, net, params, x = setup(4, sizes)
    v = rng.standard_normal(x.shape)
    _, cache = input_gradient(net, params, x)
    _, grads = input_gradient_backward(v, cache)
    eps, ones = 1e-5, np.ones((x.shape[0], 1))
    gp = net.backward(ones, net.forward(params, x + eps * v)[1])[1]
    gm = net.backward(ones, net.forward(params, x - eps * v)[1])[1]
    errs = {k: rel_error(grads[k], (gp[k] - gm[k]) / (2 * eps)) for k in params
            if k != f"b{net.num_layers - 1}"}  # the output bias: both exactly 0
    assert_all_close(errs)


def test_missing_f2_term_is_caught_by_tanh_but_not_by_relu():
    """The numpy-ml bug: drop the f″ terms of the second sweep. Exact for ReLU (f″ = 0), so a
    ReLU-only test passes; with tanh the error is tens of percent."""
    for activation in ("relu", "tanh"):
        _, net, params, x = setup(5, activation=activation)
        f = lambda: penalty(net, params, x)
        g, cache = input_gradient(net, params, x)
        _, wrong = without_second_derivative(gradient_penalty(g, 10.0)[1], cache)
        err = max(check_gradients(f, params, wrong).values())
        if activation == "relu":
            assert err <= TOLERANCE
        else:
            assert err > 0.1
            _, right = penalty_grads(net, params, x)
            assert max(check_gradients(f, params, right).values()) <= TOLERANCE


# --------------------------------------------------------------------------------------------
# The penalty's special cases
# --------------------------------------------------------------------------------------------
def test_penalty_gradient_zero_at_unit_norm():
    rng = np.random.default_rng(6)
    g = rng.standard_normal((10, 4))
    g /= np.linalg.norm(g, axis=1, keepdims=True)
    P, dg = gradient_penalty(g, 10.0)
    assert P == pytest.approx(0.0, abs=1e-28) and np.max(np.abs(dg)) < 1e-14
    # a (linear) critic with ‖∇D‖ = 1 everywhere: every parameter's penalty gradient is 0
    net = MLP((4, 6, 1), activation="identity")
    params = random_params(net, rng)
    w = params["W0"] @ params["W1"]
    params["W1"] /= np.linalg.norm(w)
    x = rng.standard_normal((9, 4))
    _, grads = penalty_grads(net, params, x)
    for k, gk in grads.items():
        assert np.max(np.abs(gk)) < 1e-12, k


def test_zero_input_gradient_is_finite():
    """‖g‖ = 0 (a constant critic): penalty λ, no NaN, zero gradient through the norm."""
    net = MLP((3, 5, 1))
    params = {k: np.zeros_like(v) for k, v in net.init(np.random.default_rng(0)).items()}
    x = np.random.default_rng(1).standard_normal((4, 3))
    g, cache = input_gradient(net, params, x)
    P, dg = gradient_penalty(g, 10.0)
    assert np.all(g == 0) and P == 10.0 and np.all(dg == 0)
    loss, parts, grads = wgan_gp_loss(net, params, x, x + 1.0, x + 0.5, lam=10.0)
    assert np.isfinite(loss) and all(np.all(np.isfinite(v)) for v in grads.values())


def test_interpolates_lie_on_the_segments():
    rng = np.random.default_rng(7)
    xe, xp = rng.standard_normal((50, 3)), rng.standard_normal((50, 3))
    x_hat, eps = interpolate(xe, xp, rng)
    assert eps.shape == (50, 1) and np.all((eps >= 0) & (eps <= 1)) and np.std(eps) > 0.1
    np.testing.assert_allclose(x_hat, eps * xp + (1 - eps) * xe)


# --------------------------------------------------------------------------------------------
# The update step
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("make", [lambda rng: Critic(4, rng), lambda rng: Discriminator(4, rng),
                                  lambda rng: Discriminator(4, rng, gp_lambda=10.0)])
def test_every_parameter_changes_after_one_update(make):
    """Every entry of every array moves. The one exception is the critic's output bias: the
    WGAN loss is invariant to D + c, so its gradient is exactly 0 (asserted instead)."""
    rng = np.random.default_rng(8)
    model = make(rng)
    before = {k: v.copy() for k, v in model.params.items()}
    xe, xp = rng.standard_normal((200, 4)), rng.standard_normal((300, 4)) + 1.0
    _, _, grads = model.loss_and_grads(xe[:128], xp[:128], np.random.default_rng(0))
    metrics = model.update(xe, xp, rng)
    for k in before:
        if isinstance(model, Critic) and k == "b2":
            assert np.all(grads[k] == 0) and np.all(model.params[k] == before[k])
        else:
            assert np.all(model.params[k] != before[k]), f"{k}: some entries did not move"
    for key in ("loss", "w_estimate", "gp", "grad_norm"):
        assert np.isfinite(metrics[key]), key


def test_penalty_alone_moves_every_parameter():
    """Expert = policy: the Wasserstein term vanishes, only the double backprop is left."""
    rng = np.random.default_rng(9)
    critic = Critic(4, rng)
    x = rng.standard_normal((128, 4))
    _, parts, grads = critic.loss_and_grads(x, x, rng)
    assert parts["w_estimate"] == pytest.approx(0.0, abs=1e-12)
    for k, g in grads.items():
        if k != "b2":
            assert np.all(g != 0), k


def test_update_with_fewer_expert_pairs_than_the_batch():
    """1 trajectory subsampled every 20th step gives ~50 pairs < 128: resample, don't crash."""
    rng = np.random.default_rng(10)
    critic = Critic(3, rng, hidden=(16, 16))
    xe, xp = rng.standard_normal((10, 3)), rng.standard_normal((40, 3))
    m = critic.update(xe, xp, rng, batch_size=128)
    assert all(np.isfinite(v) for v in m.values())
    m = critic.fit(xe, xp, rng, epochs=2, batch_size=16)
    assert np.isfinite(m["loss"])
    _, _, grads = critic.loss_and_grads(xe, xp, rng)  # unequal sizes directly
    assert all(np.all(np.isfinite(g)) for g in grads.values())


def test_sample_rows():
    rng = np.random.default_rng(11)
    x = np.arange(20.0)[:, None]
    assert len(np.unique(sample_rows(x, 20, rng))) == 20  # enough rows: without replacement
    s = sample_rows(x[:3], 50, rng)
    assert s.shape == (50, 1) and set(np.unique(s)) <= {0.0, 1.0, 2.0}
    with pytest.raises(ValueError):
        sample_rows(x[:0], 5, rng)


def test_weight_clipping_variant():
    rng = np.random.default_rng(12)
    critic = Critic(3, rng, hidden=(16, 16), lipschitz="clip", clip_value=0.01)
    m = critic.update(rng.standard_normal((64, 3)), rng.standard_normal((64, 3)) + 1, rng)
    assert m["gp"] == 0.0
    assert max(np.max(np.abs(p)) for p in critic.params.values()) <= 0.01
    with pytest.raises(ValueError, match="gp"):
        Critic(3, rng, lipschitz="spectral")


def test_state_dict_roundtrip(tmp_path):
    rng = np.random.default_rng(13)
    xe, xp = rng.standard_normal((64, 3)), rng.standard_normal((64, 3)) + 1
    a = Critic(3, rng, hidden=(16, 16))
    a.update(xe, xp, rng, batch_size=32)
    np.savez(tmp_path / "c.npz", **a.state_dict())
    b = Critic(3, np.random.default_rng(99), hidden=(16, 16))
    with np.load(tmp_path / "c.npz") as f:
        b.load_state_dict(dict(f))
    np.testing.assert_array_equal(a.values(xe), b.values(xe))
    ma = a.update(xe, xp, np.random.default_rng(5), batch_size=32)
    mb = b.update(xe, xp, np.random.default_rng(5), batch_size=32)  # Adam state restored too
    assert ma == mb
    for k in a.params:
        np.testing.assert_array_equal(a.params[k], b.params[k])
    with pytest.raises(ValueError, match="sizes"):
        Critic(3, rng, hidden=(8,)).load_state_dict(a.state_dict())


def test_discriminator_label_convention():
    """Expert = 1: after training σ(z) > ½ on expert pairs and the GAIL reward prefers them."""
    rng = np.random.default_rng(14)
    disc = Discriminator(2, rng, hidden=(16, 16))
    expert = lambda r, n: sample_gaussian(r, n, [1.0, 1.0], 0.5)
    policy = lambda r, n: sample_gaussian(r, n, [-1.0, -1.0], 0.5)
    train_steps(disc, expert, policy, rng, steps=150, batch_size=64)
    xe, xp = expert(rng, 500), policy(rng, 500)
    assert np.mean(disc.values(xe) > 0) > 0.95 and np.mean(disc.values(xp) < 0) > 0.95
    assert disc.reward(xe, "gail").mean() > disc.reward(xp, "gail").mean()


def test_critic_w1_estimate_1d():
    """Two 1-D Gaussians W = 1 apart: the trained critic's estimate is within 10 % of W1
    (theory for the penalised optimum: w ≈ W (1 + W/2λ) = 1.05)."""
    rng = np.random.default_rng(0)
    W = 1.0
    critic = Critic(1, rng, hidden=(32, 32), zero_output=True)
    expert = lambda r, n: sample_gaussian(r, n, 0.0)
    policy = lambda r, n: sample_gaussian(r, n, W)
    train_steps(critic, expert, policy, rng, steps=400)
    xe, xp = expert(rng, 20000), policy(rng, 20000)
    estimate = critic.values(xe).mean() - critic.values(xp).mean()
    exact = wasserstein1_1d(xe, xp)
    assert exact == pytest.approx(W, rel=0.03)
    assert estimate == pytest.approx(exact, rel=0.10), (estimate, exact)
    assert estimate == pytest.approx(W, rel=0.10)


def test_wasserstein1_1d_exact():
    rng = np.random.default_rng(15)
    x, y = rng.standard_normal(300), rng.standard_normal(300) + 2.0
    assert wasserstein1_1d(x, y) == pytest.approx(np.mean(np.abs(np.sort(x) - np.sort(y))))
    # unequal sizes: duplicating every sample leaves the distribution, hence W1, unchanged
    assert wasserstein1_1d(np.repeat(x, 2), y) == pytest.approx(wasserstein1_1d(x, y))
    assert wasserstein1_1d(x, x + 0.7) == pytest.approx(0.7)
    assert wasserstein1_1d([0.0], [0.0, 1.0, 2.0]) == pytest.approx(1.0)


def test_float32_critic_stays_float32_and_matches_float64():
    """The training loop runs the critic in float32 for speed: no silent upcasts, same maths."""
    from wdail_np.imitation.critic import Critic
    rng = np.random.default_rng(0)
    xe, xp = rng.standard_normal((64, 5)), rng.standard_normal((64, 5)) + 0.5
    c64 = Critic(5, np.random.default_rng(1), hidden=(16, 16))
    c32 = Critic(5, np.random.default_rng(1), hidden=(16, 16), dtype="float32")
    l64, p64, g64 = c64.loss_and_grads(xe, xp, np.random.default_rng(2))
    l32, p32, g32 = c32.loss_and_grads(xe, xp, np.random.default_rng(2))
    assert all(g.dtype == np.float32 for g in g32.values())
    assert l32 == pytest.approx(l64, rel=1e-4)
    assert g32.keys() == g64.keys() == c64.params.keys()
    last = f"b{len(c64.params) // 2 - 1}"  # the output bias: gradient exactly 0 in both (D + c leaves the loss)
    errs = {k: rel_error(g32[k], g64[k]) for k in g64 if k != last}
    assert max(errs.values()) <= 1e-5, errs  # float32's round-off (measured 2e-8 ... 2e-7), not another formula
    c32.update(xe, xp, np.random.default_rng(3))
    assert all(p.dtype == np.float32 for p in c32.params.values())
    assert c32.values(xe).dtype == np.float64  # rewards are computed in float64


def test_tanh_wd_loss_matches_finite_differences_and_is_bounded():
    """The authors' variant: tanh(D) in the Wasserstein term; penalty and reward on raw D."""
    from wdail_np.imitation.critic import Critic
    from wdail_np.checks.critic import check_critic_loss_tanh_wd
    from wdail_np.checks.gradcheck import TOLERANCE
    errs = check_critic_loss_tanh_wd(np.random.default_rng(0))
    assert max(errs.values()) <= TOLERANCE, errs
    rng = np.random.default_rng(1)
    c = Critic(3, rng, hidden=(16,), wd_loss="tanh_wd")
    xe, xp = rng.standard_normal((64, 3)) + 5.0, rng.standard_normal((64, 3)) - 5.0
    for _ in range(300):
        m = c.update(xe, xp, rng, batch_size=64)
    assert 1.0 < m["w_estimate"] <= 2.0           # a tanh gap, not a W1 estimate
    assert m["d_expert"] - m["d_policy"] < 10.0   # the raw critic stops separating (W1 here is 17)
    with pytest.raises(ValueError, match=r"unknown critic loss \(wd_loss\)"):
        Critic(3, rng, wd_loss="tanh")
