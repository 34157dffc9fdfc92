"""Find the bug: a colleague's version of a graded function, with one mistake in one line, not labelled.

A chapter hands the student a function with the signature of a graded one (``suspect(chapter)``),
shows what goes wrong with it (a curve, a number, a check that fails), and asks where, with the
tools the chapter taught (gradient checks, the chapter's worked example, probes). None of the
mistakes is one of the homework catalogue's (``homework.mistakes``): a student finds it from the
evidence, not from a list. The student's fix is graded like the homework, by the same task, cases
and known mistakes (``grade_fix``), and the package's own implementation is refused as a fix.
Which line each suspect gets wrong is written in the solutions (notebooks/solutions/), not here.

- ``SUSPECTS``: chapter -> (the graded function the suspect stands in for, the suspect);
- ``suspect(chapter)``: the function to investigate;
- ``grade_fix(chapter, fn)``: the fix's grade (a ``homework.engine.Result`` named after the
  chapter's find-the-bug), printed as one line.
"""
from __future__ import annotations

import dataclasses
from typing import Callable

import numpy as np

from ..imitation.adversary_losses import wgan_gp_loss
from .homework.engine import Result
from .homework.tasks import TASKS
from .homework.workspace import check
from .student import package_copy


def _suspect_01(net, dy, cache, need_dx=True):
    grads, dh = {}, dy
    for i, act in reversed(list(enumerate(net.activations()))):
        h, W = cache.layers[i][0]
        dz = dh * act.df(cache.zs[i])
        grads[f"W{i}"], grads[f"b{i}"] = h.T @ dz, dz.sum(axis=0)
        dh = dh @ W.T
    return dh, grads


def _suspect_02(dg, cache):
    hs, zs, ss, us, params, acts = cache.hs, cache.zs, cache.ss, cache.us, cache.params, cache.acts
    L = len(zs)
    grads = {k: np.zeros_like(p) for k, p in params.items()}
    dz_direct, du = [None] * L, dg
    for l in range(L):
        ds = du @ params[f"W{l}"]
        grads[f"W{l}"] += du.T @ ss[l]
        dz_direct[l] = ds * us[l + 1] * acts[l].d2f(zs[l])
        du = ds * acts[l].df(zs[l])
    dh = np.ones_like(us[L])
    for l in reversed(range(L)):
        dz = dz_direct[l] + dh * acts[l].df(zs[l])
        grads[f"W{l}"] += hs[l].T @ dz
        grads[f"b{l}"] += dz.sum(axis=0)
        dh = dz @ params[f"W{l}"].T
    return dh, grads


def _suspect_04(rewards, values, next_values, terminated, truncated, gamma, lam):
    rewards, values, next_values = (np.asarray(a, dtype=np.float64) for a in (rewards, values, next_values))
    terminated, truncated = np.asarray(terminated, bool), np.asarray(truncated, bool)
    deltas = rewards + gamma * (1.0 - terminated) * next_values - values
    not_done = 1.0 - (terminated | truncated)
    adv, running = np.zeros_like(deltas), 0.0
    for t in reversed(range(len(deltas))):
        running = deltas[t] + gamma * lam * running
        running = running * not_done[t]
        adv[t] = running
    return adv, adv + values


def _suspect_07(net, params, x_expert, x_policy, x_hat, lam=10.0, wd_loss="wd"):
    at = None if x_hat is None else x_hat.mean(axis=0, keepdims=True)
    return wgan_gp_loss(net, params, x_expert, x_policy, at, lam, wd_loss)


SUSPECTS: dict[str, tuple[str, Callable]] = {
    "01": ("mlp_backward", _suspect_01),
    "02": ("input_gradient_backward", _suspect_02),
    "04": ("gae", _suspect_04),
    "07": ("wgan_gp_loss", _suspect_07),
}
"""chapter -> (the graded function the suspect stands in for, the suspect)."""


def _key(chapter: str) -> str:
    c = str(chapter).removeprefix("ch")
    key = f"{int(c):02d}" if c.isdigit() else c
    if key not in SUSPECTS:
        raise KeyError(f"no find-the-bug in chapter {chapter!r}; chapters with one: {', '.join(SUSPECTS)}")
    return key


def suspect(chapter: str) -> Callable:
    """The function of chapter ``chapter`` ("01", "02", "04", "07") that has the bug."""
    return SUSPECTS[_key(chapter)][1]


def fix_label(chapter: str) -> str:
    """The name a fix's grade goes by: "the fix of chapter NN's find-the-bug (NAME)"."""
    key = _key(chapter)
    return f"the fix of chapter {key}'s find-the-bug ({SUSPECTS[key][0]})"


def grade_fix(chapter: str, fn: Callable | None, log: Callable | None = print) -> Result:
    """Grade the student's fix of chapter ``chapter``'s suspect as the homework grades the function it
    stands for (None: not attempted yet, "skipped"). The package's own implementation (the function,
    a copy of its code, or a call of it) and the suspect itself are refused with a one-line "fail".
    Returns the ``Result``, named after the find-the-bug (``fix_label``), not after the homework."""
    key = _key(chapter)
    name, bad = SUSPECTS[key]
    label = fix_label(key)
    if fn is None:
        r = Result(TASKS[name].chapter, label, "skipped", diagnosis="not attempted yet (write your fix in place of the None)")
    elif fn is bad:
        r = Result(TASKS[name].chapter, label, "fail", diagnosis="that is the colleague's function itself: fix its bug")
    elif (why := package_copy(name, fn)) is not None:
        r = Result(TASKS[name].chapter, label, "fail", diagnosis=why)
    else:
        r = dataclasses.replace(check(name, fn, log=None), name=label)
    if log:
        log(r.line())
    return r
