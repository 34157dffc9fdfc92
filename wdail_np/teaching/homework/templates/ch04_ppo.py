"""Homework, chapter 04: PPO's pieces: GAE, the Gaussian log-probability's gradient, and the
clipped surrogate of paper Eq. 10 with its backward.

Replace each ``raise NotImplementedError(...)`` with your code, then grade it:

    python -m wdail_np grade ch04

Once these pass, ``train --homework`` uses them for the policy step of a real run.
"""
import numpy as np


def gae(rewards, values, next_values, terminated, truncated, gamma, lam):
    """Generalised Advantage Estimation over one time-ordered stream of T steps.

    rewards (T,)       r_t
    values (T,)        V(s_t)
    next_values (T,)   V(s′_t) of the *true* next state, also at the last step of an episode
    terminated (T,)    bool: the episode ended in a terminal state (the robot fell)
    truncated (T,)     bool: the episode was cut by the time limit (it could have gone on)
    gamma, lam         γ and λ

    Returns ``(advantages (T,), returns (T,))``, returns = advantages + values, where Â_t is the sum
    over the rest of t's episode in the stream of (γλ)^k δ_t+k, δ_t = r_t + γ V(s′_t) − V(s_t), with
    no V(s′_t) after a termination. A terminated step has no future (nothing to bootstrap); a
    truncated one does (V(s′) of its real final state); in both cases the next row starts a new
    episode. The last step of the stream, if not terminated, is bootstrapped the same way.
    Hints: notebooks/solutions/04_ppo_from_scratch.md#hints-gae.
    """
    raise NotImplementedError("gae: compute every TD error first, then one loop backwards in time "
                              "(hint: terminated and truncated differ)")


def gaussian_log_prob_backward(dlogp, a, mean, log_std):
    """Backward of log π(a) = Σ_j [−(a_j − μ_j)²/(2σ_j²) − ℓ_j − ½ log 2π],  σ = e^ℓ.

    dlogp (N,)      ∂L/∂log π for every sample
    a, mean (N, A)  actions and the policy's means
    log_std (A,)    ℓ, one vector shared by every state

    Returns ``(dmean (N, A), dlog_std (A,))``: ∂L/∂μ per sample, and ∂L/∂ℓ summed over the batch
    (ℓ is one vector shared by every state), L the loss whose ∂L/∂log π is ``dlogp``.
    Hints: notebooks/solutions/04_ppo_from_scratch.md#hints-gaussian-log-prob-backward.
    """
    raise NotImplementedError("gaussian_log_prob_backward: differentiate one term of the sum by μ_j and by ℓ_j "
                              "(hint: ℓ is shared by every sample)")


def clipped_surrogate(ratio, adv, clip):
    """PPO's clipped surrogate as a loss to minimise, and its gradient (paper Eq. 10).

    ratio (n,)   r_t = π_θ(a_t|s_t) / π_θold(a_t|s_t)
    adv (n,)     Â_t
    clip         ε (0.2)

    Returns ``(loss, dratio (n,))`` with
        loss = −L^CLIP = −mean_t min(r_t Â_t, clip(r_t, 1 − ε, 1 + ε) Â_t)
    and dratio = ∂loss/∂r_t for every sample (chapter 04's exercise 4.1 derives it for one sample).
    Hints: notebooks/solutions/04_ppo_from_scratch.md#hints-clipped-surrogate.
    """
    raise NotImplementedError("clipped_surrogate: Eq. 10, the forward first; then ask, sample by sample, which term of "
                              "the min is active (hint: where is the gradient zero?)")
