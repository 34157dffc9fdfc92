"""Measuring imitation: how far a learner drifts from the expert, and what its critic sees.

Used by chapters 6–8 (about 270 lines):

- ``nearest_distances``: distance of each state to the nearest state of a reference set (the
  expert's), per dimension in units of the reference's std: "how far off the expert's state
  distribution is this state?"
- ``per_step_stats``: statistics of a per-step quantity across episodes of different lengths,
  step by step (the compounding error of behavioural cloning, chapter 6).
- ``binned_stats``: y against x in bins of equal counts (e.g. the action error against the
  distance from the expert's states: off the data, BC's actions are wrong).
- ``action_error``: ‖a_π(s) − a_E(s)‖, the learner's deterministic action against the expert's,
  in the states given (the expert's own, or those the learner visits).
- ``auc``: P(D(x_E) > D(x_π)), a threshold-free score of how well a critic or discriminator
  separates expert from policy pairs; comparable between the two (chapter 8).
- ``adversary_signals``: every number chapters 7–8 plot about a critic / discriminator on a set
  of expert and policy pairs.
- ``preview_advantages``: the rewards PPO would use (after its return normalisation), the GAE
  advantages and returns of a rollout, without changing the agent.
- ``LoopProbe``: watches an ``AdversarialImitation`` run without changing it (keeps each
  iteration's rollout and the adversary's full fit metrics).
- ``run_with_probe``: a whole run under a ``LoopProbe``, keeping the signals of every iteration
  and the critic values at chosen iterations (chapter 8: GAIL and WDAIL side by side).
- ``thinned_log``: a ``log`` for ``train_main`` that prints every n-th progress line.
"""
from __future__ import annotations

import copy
import time

import numpy as np

from ..imitation.critic import Discriminator
from ..imitation.double_backprop import input_gradient
from ..imitation.rewards import STD_EPS, compute_reward, reward_input
from ..imitation.wdail import train
from ..imitation.critic import critic_inputs
from ..rl.training import Hooks
from ..nn.layers import _sigmoid
from ..rl.envs import clip_action
from ..io.files import fmt_line
from ..rl.rollout import gae


def nearest_distances(queries: np.ndarray, reference: np.ndarray, mean: np.ndarray | None = None,
                      std: np.ndarray | None = None, chunk: int = 1024) -> np.ndarray:
    """min_j ‖q̃_i − r̃_j‖₂ for every query row, with x̃ = (x − mean) / std.

    queries (N, d), reference (M, d) -> (N,). ``mean``/``std`` default to the reference's own
    per-dimension statistics (std floored at 1e-8), so a distance of 1 is "one expert standard
    deviation away". Exact (brute force, ‖q‖² + ‖r‖² − 2 q·r in chunks of ``chunk`` queries:
    memory chunk × M).
    """
    q = np.asarray(queries, dtype=np.float64)
    r = np.asarray(reference, dtype=np.float64)
    assert q.ndim == 2 and r.ndim == 2 and q.shape[1] == r.shape[1], f"queries {q.shape} vs reference {r.shape}"
    if r.shape[0] == 0:
        raise ValueError("the reference set is empty")
    mean = r.mean(axis=0) if mean is None else np.asarray(mean, dtype=np.float64)
    std = r.std(axis=0) if std is None else np.asarray(std, dtype=np.float64)
    std = np.maximum(std, 1e-8)
    qn, rn = (q - mean) / std, (r - mean) / std
    r2 = np.sum(rn * rn, axis=1)  # (M,)
    out = np.empty(q.shape[0])
    for s in range(0, q.shape[0], chunk):
        qc = qn[s:s + chunk]  # (c, d)
        d2 = np.sum(qc * qc, axis=1, keepdims=True) + r2[None, :] - 2.0 * qc @ rn.T  # (c, M)
        out[s:s + chunk] = np.sqrt(np.maximum(d2.min(axis=1), 0.0))  # rounding can give −1e-15
    return out


def per_step_stats(sequences: list, quantiles=(0.25, 0.5, 0.75)) -> dict:
    """Step-by-step statistics over episodes of different lengths.

    ``sequences``: one 1-D array per episode (e.g. a distance at every step). Returns
    {"t": (T,), "mean": (T,), "alive": (T,) episodes still running at step t,
    "q25"/"q50"/"q75" (for the default quantiles): (T,)}, T the longest episode. Step t only
    averages over the episodes that lasted longer than t.
    """
    seqs = [np.asarray(s, dtype=np.float64).ravel() for s in sequences]
    if not seqs:
        raise ValueError("no sequences")
    T = max(len(s) for s in seqs)
    M = np.full((len(seqs), T), np.nan)
    for i, s in enumerate(seqs):
        M[i, :len(s)] = s
    alive = np.sum(np.isfinite(M), axis=0)
    out = {"t": np.arange(T), "alive": alive, "mean": np.nanmean(M, axis=0)}
    for q in quantiles:
        out[f"q{int(round(100 * q))}"] = np.nanquantile(M, q, axis=0)
    return out


def binned_stats(x: np.ndarray, y: np.ndarray, bins: int = 10) -> dict:
    """Sort the pairs (x_i, y_i) by x and cut them into ``bins`` consecutive groups of equal
    size (±1); per group: the median x ("x"), the median and quartiles of y ("y_q50", "y_q25",
    "y_q75") and the count ("n"). Equal counts keep every point of the curve equally reliable,
    whatever the spread of x. Each entry is (bins,) (fewer if there are fewer points)."""
    x = np.asarray(x, dtype=np.float64).ravel()
    y = np.asarray(y, dtype=np.float64).ravel()
    assert x.shape == y.shape, f"x {x.shape} vs y {y.shape}"
    if x.size == 0:
        raise ValueError("no points")
    groups = [g for g in np.array_split(np.argsort(x, kind="stable"), min(int(bins), x.size)) if g.size]
    out = {"x": np.array([np.median(x[g]) for g in groups]), "n": np.array([g.size for g in groups])}
    for q in (25, 50, 75):
        out[f"y_q{q}"] = np.array([np.quantile(y[g], q / 100) for g in groups])
    return out


def action_error(policy, expert, obs: np.ndarray, low=None, high=None) -> np.ndarray:
    """‖a_π(s) − a_E(s)‖₂ for every row of raw states ``obs`` (N, obs_dim) -> (N,): the learner's
    deterministic action against the one the expert would take in the same state (each policy
    through its own observation normaliser). With ``low``/``high`` (the env's action bounds) both
    actions are clipped first, as the env clips them: demonstrations store clipped actions, and
    an expert whose mean lies beyond a bound would otherwise look wrong where it is not."""
    obs = np.asarray(obs, dtype=np.float64)
    a = policy.act(obs, deterministic=True)
    b = expert.act(obs, deterministic=True)
    if low is not None or high is not None:
        a, b = np.clip(a, low, high), np.clip(b, low, high)
    return np.linalg.norm(a - b, axis=1)


def auc(scores_pos: np.ndarray, scores_neg: np.ndarray) -> float:
    """P(score of a random positive > score of a random negative), ties counting ½ (the area
    under the ROC curve, Mann–Whitney U / (n_pos n_neg)). 1: perfectly separated, ½: not at all.
    It ignores any additive constant or monotonic rescaling of the scores, so it means the same
    for a WGAN critic (defined up to a constant) and a GAIL discriminator."""
    p = np.sort(np.asarray(scores_pos, dtype=np.float64).ravel())
    n = np.asarray(scores_neg, dtype=np.float64).ravel()
    if p.size == 0 or n.size == 0:
        raise ValueError("auc needs at least one score on each side")
    below_or_tie = np.searchsorted(p, n, side="right")  # positives <= each negative
    below = np.searchsorted(p, n, side="left")           # positives <  each negative
    greater = p.size - below_or_tie
    ties = below_or_tie - below
    return float(np.mean((greater + 0.5 * ties) / p.size))


def adversary_signals(adversary, x_expert: np.ndarray, x_policy: np.ndarray, shape: str,
                      reward_in: str = "raw") -> dict:
    """What a critic or a discriminator says about expert pairs x_E and policy pairs x_π.

    ``reward_in`` is what the shape reads (``rewards.reward_input``): "raw", D itself, or
    "standardized", (D − μ)/σ with μ, σ over the policy pairs (the rollout), the expert pairs
    put on the same axis: the reward a run of that setting pays.

    Both kinds: ``d_expert``, ``d_policy`` (mean output, the logit z for a discriminator),
    ``gap`` = d_expert − d_policy (the critic's Wasserstein estimate, Eq. 11, on these sets),
    ``auc``, ``reward_expert`` / ``reward_policy`` (mean f(x) with ``shape``, x read as
    ``reward_in`` says, before PPO's return normalisation), ``grad_norm_policy`` (mean ‖∇_x D‖ at the policy pairs: ≈ 1 for a
    penalised critic).

    Discriminator only (σ(z) = P(expert)): ``expert_acc``, ``policy_acc``, ``accuracy`` (their
    mean), ``p_expert_policy`` = mean σ(z_π), which is also the factor ∂r/∂z of GAIL's reward
    at the policy pairs, and ``saturated`` = share of policy pairs with σ(z_π) < 0.01.
    """
    xe = np.asarray(x_expert, dtype=np.float64)
    xp = np.asarray(x_policy, dtype=np.float64)
    de, dp = adversary.values(xe), adversary.values(xp)
    g, _ = input_gradient(adversary.net, adversary.params, xp)
    if reward_in == "standardized":  # the rollout's μ and σ, for both sides
        xe_r, xp_r = (de - dp.mean()) / (dp.std() + STD_EPS), reward_input(dp, reward_in)
    else:
        xe_r, xp_r = reward_input(de, reward_in), reward_input(dp, reward_in)
    out = {"d_expert": float(de.mean()), "d_policy": float(dp.mean()), "gap": float(de.mean() - dp.mean()),
           "auc": auc(de, dp), "reward_expert": float(compute_reward(shape, xe_r).mean()),
           "reward_policy": float(compute_reward(shape, xp_r).mean()),
           "grad_norm_policy": float(np.linalg.norm(g, axis=1).mean())}
    if isinstance(adversary, Discriminator):
        sp = _sigmoid(dp)
        out.update(expert_acc=float(np.mean(de > 0)), policy_acc=float(np.mean(dp < 0)),
                   p_expert_policy=float(sp.mean()), saturated=float(np.mean(sp < 0.01)))
        out["accuracy"] = 0.5 * (out["expert_acc"] + out["policy_acc"])
    return out


def preview_advantages(agent, ro, rewards: np.ndarray) -> dict:
    """The first half of ``PPO.update`` on a copy: the rewards PPO learns from (divided by the
    running std of the discounted return if ``norm_reward``), V(s), V(s'), GAE advantages, the
    returns and the advantages normalised over the batch (``norm_adv == "batch"``, the authors';
    otherwise returned as they are). The agent is not changed (its return normaliser is
    copied, so calling ``agent.update(ro, rewards, rng)`` afterwards sees the same numbers)."""
    cfg = agent.cfg
    r = np.asarray(rewards, dtype=np.float64)
    if agent.ret_norm is not None:
        r = copy.deepcopy(agent.ret_norm).scale(r, ro.dones)
    values = agent.values(ro.obs_n)
    next_values = agent.values(ro.next_obs_n)
    adv, returns = gae(r, values, next_values, ro.terminated, ro.truncated, cfg.gamma, cfg.gae_lambda)
    adv_n = (adv - adv.mean()) / (adv.std() + cfg.adv_eps) if cfg.norm_adv == "batch" else adv
    return {"rewards": r, "values": values, "next_values": next_values, "adv": adv, "returns": returns,
            "adv_normalised": adv_n}


class LoopProbe(Hooks):
    """Watches a run of ``imitation.wdail.train`` (its hooks) without changing what it computes.

    Once the run is built it wraps the run's ``runner.collect`` and ``adversary.fit`` (on the
    instance) to keep the last rollout and the full dict of fit metrics (for GAIL this includes
    the minibatch accuracies, which the progress row leaves out). No random numbers are drawn, so
    a probed run is identical to an unprobed one. After each iteration it keeps the row (with
    "wall_seconds"), ``signals()`` (the ``adversary_signals`` of the (x_E, x_π) the adversary was
    fitted on and that produced the rewards) and, after the iterations listed in ``snapshots``, the
    adversary's outputs {"D_E", "D_pi"}; ``log(line)`` gets a progress line every ``log_every``
    iterations.
    """

    def __init__(self, snapshots=(), log=None, log_every: int = 10):
        self.snapshots, self.log, self.log_every = set(snapshots), log, log_every
        self.trainer, self.rollout, self.fit_metrics = None, None, {}
        self.rows, self.signals_seen, self.snaps = [], [], {}
        self.t0 = time.time()

    def started(self, run) -> None:
        self.trainer = run
        collect, fit = run.runner.collect, run.adversary.fit

        def _collect(*args, **kwargs):
            self.rollout = collect(*args, **kwargs)
            return self.rollout

        def _fit(*args, **kwargs):
            self.fit_metrics = fit(*args, **kwargs)
            return self.fit_metrics

        run.runner.collect = _collect
        run.adversary.fit = _fit

    def iteration(self, run, row: dict) -> None:
        cfg = run.cfg
        row["wall_seconds"] = time.time() - self.t0
        sig = self.signals()
        for k in ("expert_acc", "policy_acc"):
            if k in self.fit_metrics:
                sig[f"fit_{k}"] = self.fit_metrics[k]
        self.rows.append(row)
        self.signals_seen.append(sig)
        it = row["iteration"]
        if it in self.snapshots:
            x_e, x_pi = self.inputs()
            self.snaps[it] = {"D_E": run.adversary.values(x_e), "D_pi": run.adversary.values(x_pi)}
        if self.log is not None and (it % self.log_every == 0 or it == cfg.iterations):
            self.log(fmt_line({cfg.algo: f"it {it}/{cfg.iterations}", "steps": row["env_steps"],
                               "train": row["train_return"], "eval": row["eval_return"], "AUC": sig["auc"],
                               "gap": sig["gap"], "s": round(row["wall_seconds"])}))

    def inputs(self) -> tuple[np.ndarray, np.ndarray]:
        """(x_E, x_π) through the critic's current normaliser (unchanged since the rollout:
        the statistics take the rollout in right after it, nothing later changes them)."""
        if self.rollout is None:
            raise RuntimeError("no iteration has run yet")
        tr = self.trainer
        x_pi = critic_inputs(tr.critic_norm(), self.rollout.obs, clip_action(tr.env, self.rollout.actions))
        return tr.expert_inputs(), x_pi

    def signals(self) -> dict:
        x_e, x_pi = self.inputs()
        cfg = self.trainer.cfg
        return adversary_signals(self.trainer.adversary, x_e, x_pi, cfg.reward_shape, cfg.reward_input)


def run_with_probe(cfg, snapshots=(), log=None, log_every: int = 10) -> dict:
    """``imitation.wdail.train(cfg)`` to the end of its budget under a ``LoopProbe``.

    Returns {"trainer" (the run), "rows" (the progress rows, with "wall_seconds"), "signals" (one
    ``adversary_signals`` dict per iteration, plus the fit's minibatch "fit_expert_acc" /
    "fit_policy_acc" for a discriminator), "snapshots" ({iteration: {"D_E", "D_pi"}}, the
    adversary's outputs on the expert and policy pairs after the iterations listed in
    ``snapshots``), "seconds"}. The run itself is the one ``train_main`` would do (no files are written).
    """
    probe = LoopProbe(snapshots, log, log_every)
    run = train(cfg, hooks=probe)
    return {"trainer": run, "rows": probe.rows, "signals": probe.signals_seen, "snapshots": probe.snaps,
            "seconds": time.time() - probe.t0}


def thinned_log(every: int = 10, log=print):
    """A ``log`` for ``train_main``: prints every line except the per-iteration progress lines
    (those starting with "it "), of which it prints the first and every ``every``-th."""
    count = {"n": 0}

    def _log(line: str) -> None:
        if line.startswith("it "):
            count["n"] += 1
            if count["n"] != 1 and count["n"] % every:
                return
        log(line)

    return _log
