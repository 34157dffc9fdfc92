"""The gradient-check table that ``python -m wdail_np gradcheck`` prints, run in-process: every
registered check (numerical core, critic, PPO) passes, and a check's rows name every parameter."""
import numpy as np

from wdail_np.experiments.gradchecks import CHECKS, run_all
from wdail_np.checks.gradcheck import TOLERANCE


def test_every_registered_gradient_check_passes():
    rows = run_all(seed=0)
    names = {r[0] for r in rows}
    assert names == {name for name, _ in CHECKS}, "every registered check returns at least one row"
    assert {"ppo loss (clipped value loss)", "ppo loss (plain value loss)"} <= names
    assert any("penalty" in n for n in names) and any("gail" in n.lower() for n in names)
    failed = [r for r in rows if not r[3]]
    assert not failed, failed
    assert all(np.isfinite(r[2]) and r[2] <= TOLERANCE for r in rows)


def test_a_check_that_forgets_a_parameter_fails():
    """check_gradients compares every parameter it is given: a gradient left out is inf, a FAIL."""
    from wdail_np.checks.gradcheck import check_gradients
    x = np.array([1.0, 2.0])
    y = np.array([0.5])
    errs = check_gradients(lambda: float(np.sum(x ** 2) + 3 * y[0]), {"x": x, "y": y}, {"x": 2 * x})
    assert errs["x"] <= TOLERANCE and errs["y"] == float("inf")
    rows = run_all(checks=[("forgets y", lambda rng: errs)])
    assert [r[3] for r in rows] == [True, False]
