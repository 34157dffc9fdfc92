"""Reward shapes: names, finiteness on [−1e3, 1e3], monotonicity, signs, identities, caps."""
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from wdail_np.imitation import rewards
from wdail_np.rl import normalizers
from wdail_np.imitation.rewards import EXP_CAP, PAPER_SHAPES, compute_reward, list_shapes, reward_fn

ALL = ["linear", "sigmoid", "exp", "softplus", "neg_exp", "log_sigmoid", "gail"]
SIGNS = {"linear": "signed", "sigmoid": "positive", "exp": "positive", "softplus": "positive",
         "neg_exp": "negative", "log_sigmoid": "negative", "gail": "positive"}
WIDE = np.concatenate([np.linspace(-1e3, 1e3, 200_001), [-1e3, -745.5, -709.8, 709.8, 745.5, 1e3]])
WIDE.sort()


def test_names_and_listing():
    assert list(PAPER_SHAPES) == ALL[:6]
    assert list_shapes() == [(n, SIGNS[n]) for n in ALL]
    assert [n for n, _ in list_shapes(include_gail=False)] == ALL[:6]


def test_unknown_name_lists_the_valid_ones():
    with pytest.raises(ValueError) as e:
        reward_fn("tanh")
    for n in ALL:
        assert n in str(e.value)
    with pytest.raises(ValueError):
        compute_reward("Linear", np.zeros(3))


@pytest.mark.parametrize("name", ALL)
def test_finite_and_monotonic(name):
    r = compute_reward(name, WIDE)
    assert r.shape == WIDE.shape and r.dtype == np.float64
    assert np.all(np.isfinite(r)), name
    assert np.all(np.diff(r) >= 0), name  # non-decreasing everywhere (flat only at caps/underflow)
    mid = np.linspace(-30, 30, 6001)
    assert np.all(np.diff(compute_reward(name, mid)) > 0), name  # strictly increasing where resolvable


@given(st.floats(-1e3, 1e3), st.floats(-1e3, 1e3))
@settings(max_examples=300, deadline=None)
def test_monotonic_property(a, b):
    lo, hi = min(a, b), max(a, b)
    for name in ALL:
        assert compute_reward(name, np.array(lo)) <= compute_reward(name, np.array(hi)), name


@pytest.mark.parametrize("name", ALL)
def test_documented_sign(name):
    r = compute_reward(name, WIDE)
    mid = compute_reward(name, np.linspace(-30, 30, 601))
    if SIGNS[name] == "positive":
        assert np.all(r >= 0) and np.all(mid > 0)
    elif SIGNS[name] == "negative":
        assert np.all(r <= 0) and np.all(mid < 0)
    else:
        assert r.min() < 0 < r.max()


def test_linear_is_the_log_odds():
    """linear(x) = log σ(x) − log(1 − σ(x)): naively where both logs are finite and well
    conditioned, and via the stable log σ on the whole range."""
    x = WIDE
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        s = 1.0 / (1.0 + np.exp(-x))
        naive = np.log(s) - np.log(1.0 - s)
    ok = np.isfinite(naive) & (np.abs(x) <= 15)  # 1 − σ(x) loses digits beyond that
    assert ok.sum() > 1000
    np.testing.assert_allclose(compute_reward("linear", x[ok]), naive[ok], rtol=1e-8, atol=1e-8)
    stable = compute_reward("log_sigmoid", x) - compute_reward("log_sigmoid", -x)  # log(1−σ(x)) = log σ(−x)
    np.testing.assert_allclose(compute_reward("linear", x), stable, rtol=1e-12, atol=1e-12)


def test_formulas_at_moderate_x():
    x = np.linspace(-20, 20, 81)
    s = 1.0 / (1.0 + np.exp(-x))
    expected = {"sigmoid": s, "exp": np.exp(x), "softplus": np.log1p(np.exp(x)),
                "neg_exp": -np.exp(-x), "log_sigmoid": -np.log1p(np.exp(-x)), "gail": np.log1p(np.exp(x))}
    for name, ref in expected.items():
        np.testing.assert_allclose(compute_reward(name, x), ref, rtol=1e-12, err_msg=name)
    # softplus = −log(1 − σ(x)) and gail = −log(1 − D): checked where 1 − σ keeps its digits
    xm = np.linspace(-10, 10, 41)
    sm = 1.0 / (1.0 + np.exp(-xm))
    np.testing.assert_allclose(compute_reward("softplus", xm), -np.log(1.0 - sm), rtol=1e-9)
    np.testing.assert_array_equal(compute_reward("gail", WIDE), compute_reward("softplus", WIDE))


def test_exponential_caps():
    big = np.array([EXP_CAP, EXP_CAP + 1.0, 1e3])
    np.testing.assert_allclose(compute_reward("exp", big), np.exp(EXP_CAP))
    np.testing.assert_allclose(compute_reward("neg_exp", -big), -np.exp(EXP_CAP))
    assert np.isfinite(np.exp(EXP_CAP) ** 2)  # squares of rewards (return variance) stay finite


def test_inputs_are_not_modified_and_shapes_kept():
    x = np.arange(-3.0, 3.0).reshape(2, 3)
    x0 = x.copy()
    for name in ALL:
        r = compute_reward(name, x)
        assert r.shape == x.shape
        r[...] = 7.0
    np.testing.assert_array_equal(x, x0)


def test_return_normaliser_is_reused_not_duplicated():
    assert rewards.ReturnNormalizer is normalizers.ReturnNormalizer
    rn = rewards.ReturnNormalizer(gamma=0.99)
    r = compute_reward("exp", np.linspace(-2, 2, 50))
    out = rn.scale(r, np.zeros(50, dtype=bool))
    assert out.shape == r.shape and np.all(np.isfinite(out))
