"""``python -m wdail_np gradcheck``: every hand-written gradient of the package against central
finite differences, one row per (component, parameter).

``CHECKS`` is a plain list: the numerical core's checks, then the critic's, then PPO's. Check i
gets its own Generator seeded with ``[seed, i]``.
"""
from __future__ import annotations

import numpy as np

from ..checks import critic as critic_checks
from ..checks import nn as nn_checks
from ..checks.gradcheck import TOLERANCE
from ..checks import ppo as ppo_checks

CHECKS = nn_checks.CHECKS + critic_checks.CHECKS + ppo_checks.CHECKS


def run_all(seed: int = 0, checks=None) -> list[tuple[str, str, float, bool]]:
    """Run every check (default ``CHECKS``); rows of (component, parameter, relative error, passed)."""
    rows = []
    for i, (name, fn) in enumerate(CHECKS if checks is None else checks):
        rng = np.random.default_rng([seed, i])
        for param, err in fn(rng).items():
            rows.append((name, param, err, bool(err <= TOLERANCE)))
    return rows


def gradcheck_main(seed: int = 0, checks=None) -> int:
    """Print the table; 1 if any relative error exceeds the tolerance, else 0."""
    rows = run_all(seed, checks)
    w = max(len(r[0]) for r in rows)
    pw = max(len(r[1]) for r in rows)
    print(f"{'component':<{w}}  {'parameter':<{pw}}  {'max rel. error':>14}  result")
    for comp, param, err, ok in rows:
        print(f"{comp:<{w}}  {param:<{pw}}  {err:>14.2e}  {'pass' if ok else 'FAIL'}")
    worst = max(rows, key=lambda r: r[2])
    failed = sum(not r[3] for r in rows)
    print(f"\n{len(rows)} checks, {failed} failed; worst {worst[2]:.2e} ({worst[0]} / {worst[1]}), "
          f"tolerance {TOLERANCE:.0e}")
    return 1 if failed else 0
