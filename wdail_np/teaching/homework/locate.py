"""Where a wrong answer is wrong, when no known mistake explains it.

``locate(signature, cases, outs, refs)`` names each returned array that differs from the truth
(the package's reference) with its own relative error, the worst first, and the arrays that are
right. Where an array is the truth times a simple factor in every case, it says so, with what
that factor usually means: −1 (a sign), 2 or ½, N or 1/N (a sum for a mean, or a mean for a
sum; N read off each case's arguments: the rows of every array argument), a scalar argument
such as λ, γ or ε (applied twice, or missing), or 0 (not computed). For example
"grads['W1'] is −1 × the truth: a sign? (relative error 1.0e+00)".
"""
from __future__ import annotations

import inspect
import re

import numpy as np

from .reference import TOLERANCE, rel_error

FLOOR = 1e-8
"""Denominator floor of the relative error: outputs smaller than this are compared absolutely."""
PROPORTIONAL = 1e-5
"""How closely an output must equal c × the truth to be called proportional to it."""
SYMBOLS = {"lam": "λ", "gamma": "γ", "clip": "ε", "eps": "ε", "lr": "the learning rate"}
"""Scalar arguments by name -> how the report writes them."""


def label(key: str) -> str:
    """How the report names an output: a parameter's gradient as grads['W1'], the rest as is."""
    m = re.fullmatch(r"d([Wb]\d*)", key)
    return f"grads[{m[1]!r}]" if m else key


def _fmt(v: float) -> str:
    return f"{v:g}"


def factors(signature: inspect.Signature | None, args: tuple, kwargs: dict) -> list[tuple[float, str, str]]:
    """(value, how it is written, what it suggests) of the simple factors of one case."""
    out = [(0.0, "0", "not computed, or a term dropped?"), (-1.0, "−1", "a sign?"),
           (2.0, "2", "a factor 2 too many (a square's derivative, a term counted twice?)"),
           (0.5, "½", "a factor 2 missing?"), (-2.0, "−2", "a sign and a factor 2?"),
           (-0.5, "−½", "a sign and a factor 2 missing?")]
    named = {}
    if signature is not None:
        try:
            named = dict(signature.bind_partial(*args, **kwargs).arguments)
        except TypeError:
            named = {}
    values = list(named.items()) or [(f"argument {i}", a) for i, a in enumerate(args)]
    rows = sorted({a.shape[0] for _, a in values if isinstance(a, np.ndarray) and a.ndim >= 1 and a.shape[0] > 2})
    for n in rows:
        out += [(float(n), f"N = {n}", "a sum where the mean over the N rows belongs?"),
                (1.0 / n, f"1/N (N = {n})", "a mean where a sum belongs (or 1/N twice)?")]
    for name, v in values:
        if isinstance(v, (float, int)) and not isinstance(v, bool) and v not in (0, 1, -1):
            sym = SYMBOLS.get(name, name)
            out += [(float(v), f"{sym} (= {_fmt(v)})", f"{sym} applied twice?"),
                    (1.0 / float(v), f"1/{sym} (= {_fmt(1 / v)})", f"{sym} missing?")]
    return out


def _ratio(got: np.ndarray, want: np.ndarray) -> float | None:
    """c when ``got`` ≈ c × ``want`` (within PROPORTIONAL), else None."""
    nw = float(np.sum(want * want))
    if not np.isfinite(nw) or nw < FLOOR ** 2:
        return None
    c = float(np.sum(got * want)) / nw
    return c if rel_error(got, c * want, tiny=FLOOR) <= PROPORTIONAL or np.linalg.norm(got) <= FLOOR else None


def _factor_of(c: float, candidates) -> tuple[str, str] | None:
    for value, written, hint in candidates:
        if abs(c - value) <= 1e-4 * max(abs(value), 1e-3):
            return written, hint
    return None


def locate(signature, cases: list, outs: list, refs: list, bottom_up: bool = False) -> str | None:
    """The report (module docstring) for outcomes ``outs`` (dicts of arrays, one per case)
    against ``refs``; None when some outcome is not a dict of arrays shaped as the reference's
    or nothing differs. ``bottom_up``: the layers' gradients come from the second sweep of the
    double backprop, which runs up the network before it comes back down (the wording says so)."""
    if not all(isinstance(o, dict) for o in outs):
        return None
    worst, ratios = {}, {}
    for case, out, ref in zip(cases, outs, refs):
        cands = factors(signature, case.args, case.kwargs)
        for key, want in ref.items():
            got = out.get(key)
            if got is None or got.shape != want.shape or not np.all(np.isfinite(got)):
                return None
            errs = [rel_error(got, want, tiny=FLOOR)] + [rel_error(got, t, tiny=FLOOR) for t in [case.fd.get(key)]
                                                           if t is not None]
            worst[key] = max(worst.get(key, 0.0), *errs)
            if rel_error(got, want, tiny=FLOOR) > TOLERANCE:
                c = _ratio(got, want)
                found = None if c is None else _factor_of(c, cands)
                if want.size > 1 and c is not None and found is None:
                    found = (f"{c:.3g}", "a constant factor")
                ratios.setdefault(key, []).append(None if found is None else (*found, c))
    wrong = sorted((k for k in worst if worst[k] > TOLERANCE), key=lambda k: -worst[k])
    if not wrong:
        return None
    groups = {}  # (how the factor is written, its hint) or the key alone -> keys, worst first
    for k in wrong:
        seen = ratios.get(k, [])
        if seen and all(f is not None for f in seen) and len({f[1] for f in seen}) == 1:
            groups.setdefault((" or ".join(dict.fromkeys(f[0] for f in seen)), seen[0][1]), []).append(k)
        elif seen and all(f is not None for f in seen) and np.allclose([f[2] for f in seen], seen[0][2], rtol=1e-4):
            groups.setdefault((f"{seen[0][2]:.3g}", "a constant factor"), []).append(k)  # named differently by case
        else:
            groups.setdefault(k, []).append(k)
    parts = []
    for g, keys in groups.items():
        names = ", ".join(label(k) for k in keys)
        err = f"relative error {worst[keys[0]]:.1e}"
        term = None if isinstance(g, tuple) else _term_off(g, signature, cases, outs, refs)
        if isinstance(g, tuple):
            parts.append(f"{names} {'is' if len(keys) == 1 else 'are'} {g[0]} × the truth: {g[1]} ({err})")
        elif term:
            parts.append(f"{names}: {term} ({err})")
        else:
            parts.append(f"{names}: {err}")
    right = [label(k) for k in worst if k not in wrong]
    return ("wrong, worst first: " + "; ".join(parts) + (f"; right: {', '.join(right)}" if right else "")
            + _entry_layer(wrong, list(worst), bottom_up))


def _term_off(key: str, signature, cases: list, outs: list, refs: list) -> str | None:
    """For a wrong scalar output that the truth makes a combination of the other scalar outputs
    (the critic's loss −L_wd + λ L_gp of its parts): the one term whose coefficient in the
    answer is a simple factor × the truth's, e.g. "the gp term is λ (= 10) × the truth's"."""
    if any(key not in r for r in refs):  # an output some cases do not have (a deeper net's db3)
        return None
    others = [k for k in refs[0] if k != key and all(k in r for r in refs) and refs[0][k].ndim == 0]
    if refs[0][key].ndim != 0 or not others or len(refs) < len(others):
        return None
    A = np.array([[float(r[k]) for k in others] for r in refs])
    truth_y = np.array([float(r[key]) for r in refs])
    mine_y = np.array([float(o[key]) for o in outs])
    if np.linalg.matrix_rank(A) < len(others):
        return None
    truth = np.linalg.lstsq(A, truth_y, rcond=None)[0]
    mine = np.linalg.lstsq(A, mine_y, rcond=None)[0]
    if (np.linalg.norm(A @ truth - truth_y) > 1e-9 * max(np.linalg.norm(truth_y), FLOOR)
            or np.linalg.norm(A @ mine - mine_y) > PROPORTIONAL * max(np.linalg.norm(mine_y), FLOOR)):
        return None  # not a combination of the parts
    off = [(k, m / t) for k, t, m in zip(others, truth, mine) if abs(t) > FLOOR and abs(m / t - 1.0) > PROPORTIONAL]
    if len(off) != 1 or any(abs(t) <= FLOOR and abs(m) > FLOOR for t, m in zip(truth, mine)):
        return None
    k, c = off[0]
    found = _factor_of(c, [f for f in factors(signature, cases[0].args, cases[0].kwargs) if f[0] != 0.0])
    return f"its {k} term is {found[0]} × the truth's: {found[1]}" if found else None


def _entry_layer(wrong: list[str], keys: list[str], bottom_up: bool = False) -> str:
    """For the layers' gradients of a network (dW0, db0, dW1, ...): the top layer that is wrong,
    when every layer above it is right (a backward sweep goes wrong there and below)."""
    layer = lambda k: int(m[1]) if (m := re.fullmatch(r"d[Wb](\d+)", k)) else None
    layers = {layer(k) for k in keys} - {None}
    bad = {layer(k) for k in wrong} - {None}
    if not bad or len(layers) < 2 or max(bad) == max(layers):
        return ""
    top = max(bad)
    if bottom_up:
        return (f"; layers {top + 1} to {max(layers)} are right, layers 0 to {top} are not: the second sweep carries "
                f"ū up from layer 0 (ū_ℓ₊₁ = ū_ℓ W_ℓ ⊙ f′) and then backpropagates z̄ down, so what layers 0 to {top} "
                f"get wrong comes from layer {top} or below it: its f″ term z̄ = s̄ ⊙ u ⊙ f″(z), or the ū it receives")
    return (f"; the layers above {top} are right: the error enters at layer {top} (its f′, or the dh it gets "
            f"from layer {top + 1})")
