"""The notebooks' exercises with a check, one ``Exercise`` each: what the notebook hands over, the
truth, the published solution and the known mistakes (graded by ``teaching.exercises``).

The truth is never the student's formula written again: gradients come from central finite
differences (float64), values from the package's own implementation or from a definition
(a run's rows, an exact expectation). ``solution`` is the published solution, as the notebooks'
"Solutions" sections give it; the tests check that every solution passes and every known mistake
fails and is named.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from ..imitation.demos import load_demos
from ..imitation.double_backprop import input_gradient
from ..imitation.rewards import compute_reward
from ..checks.gradcheck import TOLERANCE, numerical_gradient, numerical_vjp
from ..nn.layers import ACTIVATIONS
from ..experiments.stats import iqm, stratified_bootstrap_ci
from ..rl.evaluation import normalized_score
from ..rl.rollout import gae
from .homework.engine import Mistake
from .probes import auc
from .toy import wasserstein1_1d


@dataclass(frozen=True)
class Exercise:
    """One exercise with a check. ``given`` names what the notebook hands over; ``truth(**given)``
    is the right answer; ``kind`` how an answer is compared: "array" (relative error ≤ ``tol``),
    "integer" (exactly) or "number" (relative difference ≤ ``tol``)."""

    number: str
    title: str
    given: tuple
    truth: Callable[..., Any]
    solution: Callable[..., Any]
    mistakes: tuple = ()
    kind: str = "array"
    tol: float = 1e-9

    @property
    def label(self) -> str:
        return f"Exercise {self.number} ({self.title})"


def _one_count(counts: set) -> int:
    if len(counts) != 1:
        raise ValueError(f"the demo file gives different pair counts for different offsets: {sorted(counts)}")
    return counts.pop()


def _sigmoid(z):
    return 1.0 / (1.0 + np.exp(-z))


def _fd(f, x):
    """Central differences of the scalar f() in x, on a copy of x (the student's array stays put)."""
    x = np.array(x, dtype=np.float64)
    return numerical_gradient(lambda: f(x), x)


def _fd_vjp(f, x, dout):
    """Σ dout ⊙ ∂f(x)/∂x by central differences, on a copy of x."""
    x = np.array(x, dtype=np.float64)
    return numerical_vjp(lambda: f(x), x, dout)


def _surrogate(r, A, eps):
    return np.minimum(r * A, np.clip(r, 1 - eps, 1 + eps) * A)


def _returns(rewards, values, next_values, terminated, truncated, gamma, bootstrap_terminal=False):
    """Discounted returns to the end of each episode, bootstrapped at truncations and at the end."""
    out, nxt, T = np.zeros(len(rewards)), 0.0, len(rewards)
    for t in range(T - 1, -1, -1):
        if terminated[t] and not bootstrap_terminal:
            nxt = rewards[t]
        elif terminated[t] or truncated[t] or t == T - 1:
            nxt = rewards[t] + gamma * next_values[t]
        else:
            nxt = rewards[t] + gamma * nxt
        out[t] = nxt
    return out


def _expert_draws(epochs, rollout_steps, batch, n_expert):
    """Expert pairs drawn per expert pair in one iteration: every minibatch of the rollout's passes
    draws as many expert pairs as it holds policy pairs (``Critic.fit``)."""
    per_pass = sum(len(range(s, min(s + batch, rollout_steps))) for s in range(0, rollout_steps, batch))
    return epochs * per_pass / n_expert


BOOT_REPS = 2000
"""Resamples of exercise 10.1's bootstrap (drawn with ``np.random.default_rng(0)``)."""


def _middle_half_mean(x):
    x = np.sort(np.asarray(x, dtype=np.float64))
    cut = len(x) // 4
    return float(np.mean(x[cut:len(x) - cut]))


def _cut_low_only(x):
    x = np.sort(np.asarray(x, dtype=np.float64))
    return float(np.mean(x[len(x) // 4:]))


def _iqm_and_interval(scores, centre=_middle_half_mean, boot=None):
    """[IQM, 2.5 %, 97.5 %] by hand: BOOT_REPS resamples of the n scores with replacement
    (``default_rng(0).integers(0, n, size=(BOOT_REPS, n))``), ``boot`` (default ``centre``) of each,
    and the percentiles of those (``np.quantile``)."""
    x = np.asarray(scores, dtype=np.float64)
    idx = np.random.default_rng(0).integers(0, len(x), size=(BOOT_REPS, len(x)))
    stats = np.array([(boot or centre)(x[row]) for row in idx])
    return np.array([centre(x), np.quantile(stats, 0.025), np.quantile(stats, 0.975)])


def _bc_residual(policy, obs_n, act):
    return np.mean((np.asarray(act) - policy.mean(obs_n)) ** 2, axis=0)


def _critic_steps(epochs, steps_per_epoch):
    return int(np.sum(epochs)) * int(steps_per_epoch)


def _smallest(pred):
    return next(n for n in range(1, 1_000_000) if pred(n))


_tanh = ACTIVATIONS["tanh"]
M = Mistake  # Mistake(name, hint, fn(**given) -> the wrong answer)

EXERCISES: dict[str, Exercise] = {e.number: e for e in [
    Exercise("1.1", "sigmoid backward", ("z", "dy"),
             truth=lambda z, dy: _fd_vjp(_sigmoid, z, dy),
             solution=lambda z, dy: dy * _sigmoid(z) * (1 - _sigmoid(z)),
             mistakes=(M("σ′ written with z", "σ′(z) = σ(z)(1 − σ(z)): use σ(z), not z", lambda z, dy: dy * z * (1 - z)),
                       M("upstream gradient dropped", "the chain rule multiplies by dy", lambda z, dy: _sigmoid(z) * (1 - _sigmoid(z))),
                       M("σ in place of σ′", "dz = dy ⊙ σ′(z), not dy ⊙ σ(z)", lambda z, dy: dy * _sigmoid(z))),
             tol=TOLERANCE),
    Exercise("1.2", "MSE, mean over the batch only", ("p", "t"),
             truth=lambda p, t: _fd(lambda x: np.sum((x - t) ** 2) / len(x), p),
             solution=lambda p, t: 2 * (p - t) / len(p),
             mistakes=(M("mean over every element", "this loss divides by N only, mse_loss by N·D", lambda p, t: 2 * (p - t) / np.size(p)),
                       M("factor 2 dropped", "d(u²)/du = 2u", lambda p, t: (p - t) / len(p)),
                       M("sign flipped", "∂/∂p of (p − t)² is +2(p − t)", lambda p, t: 2 * (t - p) / len(p))),
             tol=TOLERANCE),
    Exercise("2.1", "dD/dx", ("net", "params", "x"),
             truth=lambda net, params, x: _fd(lambda u: float(np.sum(net.forward(params, u)[0])), x),
             solution=lambda net, params, x: (_tanh.df(x @ params["W0"] + params["b0"]) * params["W1"][:, 0]) @ params["W0"].T,
             mistakes=(M("f′ dropped", "the hidden layer's tanh′(z₀) multiplies each row",
                         lambda net, params, x: np.tile(params["W1"][:, 0] @ params["W0"].T, (len(x), 1))),
                       M("tanh′ written with z", "tanh′(z) = 1 − tanh²(z), not 1 − z²",
                         lambda net, params, x: ((1 - (x @ params["W0"] + params["b0"]) ** 2) * params["W1"][:, 0]) @ params["W0"].T)),
             tol=TOLERANCE),
    Exercise("2.2", "dP/dW1", ("net", "params", "x", "v"),
             truth=lambda net, params, x, v: _fd(lambda w: float(np.sum(v * input_gradient(net, {**params, "W1": w}, x)[0])), params["W1"]),
             solution=lambda net, params, x, v: ((v @ params["W0"]) * _tanh.df(x @ params["W0"] + params["b0"])).sum(axis=0)[:, None],
             mistakes=(M("f′ dropped", "ū₁ = (v W₀) ⊙ f′(z₀): the backward sweep passes the hidden layer's f′",
                         lambda net, params, x, v: (v @ params["W0"]).sum(axis=0)[:, None]),),
             tol=TOLERANCE),
    Exercise("2.3", "dP/db0", ("net", "params", "x", "v"),
             truth=lambda net, params, x, v: _fd(lambda b: float(np.sum(v * input_gradient(net, {**params, "b0": b}, x)[0])), params["b0"]),
             solution=lambda net, params, x, v: ((v @ params["W0"]) * params["W1"][:, 0] * _tanh.d2f(x @ params["W0"] + params["b0"])).sum(axis=0),
             mistakes=(M("missing f″ term", "b₀ enters g only through f′(z₀), so ∂P/∂b₀ is made of f″ (zero only for ReLU)",
                         lambda net, params, x, v: np.zeros_like(params["b0"])),
                       M("f′ in place of f″", "differentiate f′(z₀) once more: f″",
                         lambda net, params, x, v: ((v @ params["W0"]) * params["W1"][:, 0] * _tanh.df(x @ params["W0"] + params["b0"])).sum(axis=0))),
             tol=TOLERANCE),
    Exercise("3.1", "W1 by sorting", ("a", "b"),
             truth=lambda a, b: wasserstein1_1d(a, b),
             solution=lambda a, b: np.mean(np.abs(np.sort(a) - np.sort(b))),
             mistakes=(M("samples not sorted", "in 1-D the optimal plan matches the order statistics: sort both",
                         lambda a, b: np.mean(np.abs(a - b))),
                       M("difference of the means", "|E a − E b| is only a lower bound of W₁",
                         lambda a, b: abs(np.mean(a) - np.mean(b)))),
             kind="number"),
    Exercise("3.2", "d softplus/dz", ("z",),
             truth=lambda z: _fd(lambda u: float(np.sum(compute_reward("gail", u))), z),
             solution=lambda z: 1 / (1 + np.exp(-z)),
             mistakes=(M("1 − σ(z)", "d/dz softplus(z) = σ(z), not σ(−z)", lambda z: _sigmoid(-z)),
                       M("σ′(z)", "softplus′ is σ itself, not its derivative", lambda z: _sigmoid(z) * (1 - _sigmoid(z)))),
             tol=TOLERANCE),
    Exercise("4.1", "d L^CLIP / d r", ("r", "A", "eps"),
             truth=lambda r, A, eps: _fd(lambda u: float(np.sum(_surrogate(u, A, eps))), r),
             solution=lambda r, A, eps: A * (r * A <= np.clip(r, 1 - eps, 1 + eps) * A),
             mistakes=(M("clip ignored", "where the clipped term is the smaller one the gradient is 0", lambda r, A, eps: np.asarray(A, float)),
                       M("clip on the wrong side", "the surrogate is the min of the two terms, not the max",
                         lambda r, A, eps: A * (r * A >= np.clip(r, 1 - eps, 1 + eps) * A))),
             tol=TOLERANCE),
    Exercise("4.2", "λ = 1 gives discounted returns", ("rewards", "values", "next_values", "terminated", "truncated", "gamma"),
             truth=lambda rewards, values, next_values, terminated, truncated, gamma:
                 gae(*(np.asarray(a) for a in (rewards, values, next_values, terminated, truncated)), gamma, 1.0)[1],
             solution=_returns,
             mistakes=(M("bootstrapping after termination", "a terminated step has no future: no γV(s′) there",
                         lambda **g: _returns(**g, bootstrap_terminal=True)),
                       M("no bootstrap at truncation", "a truncated episode goes on: add γV(s′) there",
                         lambda **g: _returns(**{**g, "terminated": np.asarray(g["terminated"]) | np.asarray(g["truncated"])}))),
             ),
    Exercise("5.1", "normalised score", ("R_learner", "R_rand", "R_exp"),
             truth=lambda R_learner, R_rand, R_exp: normalized_score(R_learner, R_rand, R_exp),
             solution=lambda R_learner, R_rand, R_exp: (R_learner - R_rand) / (R_exp - R_rand),
             mistakes=(M("random return left out", "0 is the random policy's return: subtract it above and below",
                         lambda R_learner, R_rand, R_exp: R_learner / R_exp),),
             kind="number"),
    Exercise("5.2", "the paper's smallest data set", ("path",),
             truth=lambda path: _one_count({len(load_demos(path, num_trajs=1, subsample=20, rng=np.random.default_rng(k))) for k in range(5)}),
             solution=lambda path: 50,
             mistakes=(M("every pair", "only every 20th pair is kept", lambda path: 1000),
                       M("one too many", "offset, offset + 20, … stays below 1000 for any offset < 20", lambda path: 51),
                       M("one too few", "offset, offset + 20, … stays below 1000 for any offset < 20", lambda path: 49)),
             kind="integer"),
    Exercise("6.1", "the maximum-likelihood σ", ("policy", "obs_n", "act"),
             truth=lambda policy, obs_n, act: 0.5 * np.log(_bc_residual(policy, obs_n, act)),
             solution=lambda policy, obs_n, act: np.log(np.sqrt(np.mean((act - policy.mean(obs_n)) ** 2, axis=0))),
             mistakes=(M("½ dropped", "ℓ is the log of σ, half the log of the variance",
                         lambda policy, obs_n, act: np.log(_bc_residual(policy, obs_n, act))),
                       M("σ, not log σ", "the policy's parameter is the log-std ℓ",
                         lambda policy, obs_n, act: np.sqrt(_bc_residual(policy, obs_n, act))),
                       M("residual about zero", "the residual is a − μ(s), not a",
                         lambda policy, obs_n, act: 0.5 * np.log(np.mean(np.asarray(act) ** 2, axis=0)))),
             tol=1e-8),
    Exercise("6.2", "the T² of compounding errors", ("eps", "T"),
             truth=lambda eps, T: float(np.sum(1 - (1 - eps) ** np.arange(1, T + 1))),
             solution=lambda eps, T: sum(1 - (1 - eps) ** t for t in range(1, T + 1)),
             mistakes=(M("εT", "εT counts independent mistakes; here one mistake spoils every later step", lambda eps, T: eps * T),
                       M("½εT²", "the small-ε approximation needs εT ≪ 1; here εT = 2", lambda eps, T: 0.5 * eps * T ** 2)),
             kind="number", tol=0.02),
    Exercise("7.1", "the number of critic steps", ("epochs", "steps_per_epoch"),
             truth=_critic_steps,
             solution=lambda epochs, steps_per_epoch: int(np.sum(epochs)) * steps_per_epoch,
             mistakes=(M("warm-up forgotten", "the first warmup_iters iterations train warmup_epochs passes",
                         lambda epochs, steps_per_epoch: len(epochs) * int(epochs[-1]) * steps_per_epoch),
                       M("one step per pass", "a pass over the rollout is ⌈T / critic_batch⌉ Adam steps",
                         lambda epochs, steps_per_epoch: int(np.sum(epochs)))),
             kind="integer"),
    Exercise("7.2", "how often the critic sees each expert pair", ("epochs", "rollout_steps", "batch", "n_expert"),
             truth=_expert_draws,
             solution=lambda epochs, rollout_steps, batch, n_expert: epochs * rollout_steps / n_expert,
             mistakes=(M("one pass only", "the critic makes critic_epochs passes over the rollout in one iteration",
                         lambda epochs, rollout_steps, batch, n_expert: rollout_steps / n_expert),
                       M("one minibatch only", "every step of every pass draws its own expert minibatch",
                         lambda epochs, rollout_steps, batch, n_expert: batch / n_expert),
                       M("steps, not pairs", "each step draws a whole minibatch of expert pairs, not one",
                         lambda epochs, rollout_steps, batch, n_expert: epochs * -(-rollout_steps // batch) / n_expert)),
             kind="number"),
    Exercise("8.1", "the optimal discriminator", ("mu", "x"),
             truth=lambda mu, x: (-0.5 * np.asarray(x) ** 2) - (-0.5 * (np.asarray(x) - mu) ** 2),
             solution=lambda mu, x: mu ** 2 / 2 - mu * x,
             mistakes=(M("ratio upside down", "z* = log ρ_E/ρ_π, the expert's density on top", lambda mu, x: mu * x - mu ** 2 / 2),
                       M("ratio, not its log", "σ(z*) = ρ_E/(ρ_E + ρ_π) makes z* the log-ratio",
                         lambda mu, x: np.exp(mu ** 2 / 2 - mu * x))),
             ),
    Exercise("8.2", "AUC from its definition", ("D_E", "D_pi"),
             truth=lambda D_E, D_pi: auc(D_E, D_pi),
             solution=lambda D_E, D_pi: np.mean((D_E[:, None] > D_pi[None, :]) + 0.5 * (D_E[:, None] == D_pi[None, :])),
             mistakes=(M("AUC the wrong way round", "count pairs where the expert's value is the higher", lambda D_E, D_pi: 1 - auc(D_E, D_pi)),),
             kind="number", tol=1e-12),
    Exercise("9.1", "how far ahead does the survival bonus look", ("gamma",),
             truth=lambda gamma: _smallest(lambda n: 1 - gamma ** n >= 0.9),
             solution=lambda gamma: int(np.ceil(np.log(0.1) / np.log(gamma))),
             mistakes=(M("one step short", "the smallest L with 1 − γ^L ≥ 0.9: check the boundary", lambda gamma: _smallest(lambda n: 1 - gamma ** n >= 0.9) - 1),
                       M("90 % of the horizon 1/(1 − γ)", "G(L) = r(1 − γ^L)/(1 − γ): solve γ^L ≤ 0.1", lambda gamma: int(round(0.9 / (1 - gamma))))),
             kind="integer"),
    Exercise("9.2", "reading a run folder", ("rows",),
             truth=lambda rows: float(np.mean([row["train_episode_length"] for row in rows[:5]])),
             solution=lambda rows: float(np.mean([r["train_episode_length"] for r in rows[:5]])),
             mistakes=(M("every iteration", "the first 5 iterations only", lambda rows: float(np.mean([r["train_episode_length"] for r in rows]))),
                       M("the last 5 iterations", "the first 5 rows of progress.csv", lambda rows: float(np.mean([r["train_episode_length"] for r in rows[-5:]])))),
             kind="number"),
    Exercise("10.1", "an IQM and its bootstrap interval by hand", ("scores",),
             truth=lambda scores: np.array([iqm(scores), *stratified_bootstrap_ci(scores, iqm, reps=BOOT_REPS,
                                                                                 rng=np.random.default_rng(0))]),
             solution=lambda scores: _iqm_and_interval(scores),
             mistakes=(M("the mean for the IQM", "the IQM drops the lowest and the highest ⌊n/4⌋ scores first",
                         lambda scores: _iqm_and_interval(scores, centre=np.mean)),
                       M("the median for the IQM", "the IQM is the mean of the middle half, not its middle value",
                         lambda scores: _iqm_and_interval(scores, centre=np.median)),
                       M("an interval of the mean", "bootstrap the statistic you report: the IQM of each resample",
                         lambda scores: _iqm_and_interval(scores, boot=np.mean)),
                       M("a quarter cut from one end only", "cut ⌊n/4⌋ scores from each end",
                         lambda scores: _iqm_and_interval(scores, centre=_cut_low_only, boot=_cut_low_only))),
             ),
    Exercise("10.2", "how many seeds", ("s",),
             truth=lambda s: _smallest(lambda k: s / np.sqrt(k) <= 0.05),
             solution=lambda s: int(np.ceil((s / 0.05) ** 2)),
             mistakes=(M("rounded down", "the rule is 'at most 0.05': round k up", lambda s: int(np.floor((s / 0.05) ** 2))),
                       M("standard error s/k", "the standard error of a mean is s/√k", lambda s: int(np.ceil(s / 0.05)))),
             kind="integer"),
]}
"""number -> the exercise, in the order of the chapters."""
