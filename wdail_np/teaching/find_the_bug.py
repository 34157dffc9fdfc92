"""Find the bug: a training that does not learn, with one mistake in one function, not labelled.

A chapter hands the student a function with the signature of a graded one (``suspect(chapter)``),
shows that training with it goes wrong, and asks why, with the tools the chapter taught (gradient
checks, probes, curves). The student's fix is graded like the homework: by the same task, cases
and known mistakes (``grade_fix``). Which mistake each suspect makes is written in the solutions
(notebooks/solutions/), not here in words.

- ``SUSPECTS``: chapter -> (the graded function the suspect stands in for, the suspect);
- ``suspect(chapter)``: the function to investigate;
- ``grade_fix(chapter, fn)``: the fix's grade (a ``homework.engine.Result``), printed as one line;
- ``ppo_iterations``: a few PPO iterations on an environment's own reward with ``overrides``
  (chapter 04 compares a run with the suspect and one with the fix).
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from ..imitation.adversary_losses import wgan_gp_loss
from ..rl.envs import env_dims, make_env
from ..rl.ppo import PPO, clipped_surrogate
from ..rl.config import PPOConfig
from ..rl.rollout import Streams
from .homework.mistakes import without_second_derivative
from .homework.workspace import check


def _suspect_01(net, dy, cache, need_dx=True):
    hs = cache.hs
    grads, dh = {}, dy
    for i, act in reversed(list(enumerate(net.activations()))):
        dz = dh
        grads[f"W{i}"], grads[f"b{i}"] = hs[i].T @ dz, dz.sum(axis=0)
        dh = dz @ cache.layers[i][0][1].T
    return dh, grads


def _suspect_02(dg, cache):
    return without_second_derivative(dg, cache)


def _suspect_04(ratio, adv, clip):
    loss, dratio = clipped_surrogate(ratio, adv, clip)
    return -loss, -dratio


def _suspect_07(net, params, x_expert, x_policy, x_hat, lam=10.0, wd_loss="wd"):
    return wgan_gp_loss(net, params, x_policy, x_expert, x_hat, lam, wd_loss)


SUSPECTS: dict[str, tuple[str, Callable]] = {
    "01": ("mlp_backward", _suspect_01),
    "02": ("input_gradient_backward", _suspect_02),
    "04": ("clipped_surrogate", _suspect_04),
    "07": ("wgan_gp_loss", _suspect_07),
}
"""chapter -> (the graded function the suspect stands in for, the suspect)."""


def _entry(chapter: str) -> tuple[str, Callable]:
    key = f"{int(str(chapter).removeprefix('ch')):02d}" if str(chapter).removeprefix("ch").isdigit() else chapter
    if key not in SUSPECTS:
        raise KeyError(f"no find-the-bug in chapter {chapter!r}; chapters with one: {', '.join(SUSPECTS)}")
    return SUSPECTS[key]


def suspect(chapter: str) -> Callable:
    """The function of chapter ``chapter`` ("01", "02", "04", "07") that has the bug."""
    return _entry(chapter)[1]


def grade_fix(chapter: str, fn: Callable | None, log: Callable | None = print):
    """Grade the student's fix of chapter ``chapter``'s suspect as the homework grades the function it
    stands for (None: not attempted yet, "skipped"). Returns the ``Result``."""
    name, _ = _entry(chapter)
    if fn is None:
        fn = _not_yet(name)
    return check(name, fn, log=log)


def _not_yet(name: str) -> Callable:
    def open_stub(*args, **kwargs):
        raise NotImplementedError(f"{name}: write your fix in place of the None")
    return open_stub


def ppo_iterations(env_id: str, iterations: int, seed: int, overrides: dict | None = None,
                   cfg: PPOConfig | None = None) -> list[float]:
    """Mean return of the episodes that ended in each of ``iterations`` PPO iterations on the env's own
    reward (nan for an iteration in which none ended), the PPO given ``overrides``."""
    cfg = cfg or PPOConfig()
    rng = np.random.default_rng(seed)
    env = make_env(env_id, seed=seed)
    agent = PPO(*env_dims(env), cfg, rng, total_iters=iterations, overrides=overrides)
    env.close()
    runner, returns = Streams(env_id, 1, seed, cfg.rollout_steps), []
    try:
        for _ in range(iterations):
            ro = agent.collect(runner)
            returns.append(float(np.mean(ro.episode_returns)) if len(ro.episode_returns) else float("nan"))
            agent.update(ro, ro.env_rewards, rng)
    finally:
        runner.close()
    return returns
