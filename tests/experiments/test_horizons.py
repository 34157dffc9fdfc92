"""Experiment 3's evaluation with and without termination (``wdail_np.experiments.horizons``)."""
import os

import numpy as np
import pytest

from wdail_np.experiments import horizons as H
from wdail_np.experiments import results as R
from wdail_np.rl.evaluation import evaluate_policy
from wdail_np.rl.policy import GaussianPolicy

from test_results_io import fake_run


def test_random_policy_falls_and_the_fixed_horizon_keeps_going():
    term = H.rollouts(None, False, seed=3, episodes=2)
    fh = H.rollouts(None, True, seed=3, episodes=2)
    assert term["length"] < 1000 and term["first_unhealthy"] == term["length"]  # the task ends at the first fall
    assert fh["length"] == 1000 and fh["healthy_fraction"] < 0.5 and fh["first_unhealthy"] < 1000
    assert fh["return"] < term["return"]  # no healthy reward once fallen, control costs go on


@pytest.mark.slow
def test_evaluate_runs_reproduces_the_training_evaluation(tmp_path):
    # a run folder with an (untrained) policy: the 'with termination' column is train's own evaluation
    pol = GaussianPolicy(11, 3, rng=np.random.default_rng(1), log_std_init=-1.0)
    out = str(tmp_path)
    fake_run(out, "Hopper-v5", "wdail", "linear", 4, 2, [0.0], fh=True, critic_loss="tanh_wd")
    fake_run(out, "Hopper-v5", "wdail", "exp", 4, 2, [0.0], finished=False)  # unfinished: skipped
    folder = os.path.join(out, "Hopper-v5", "wdail-linear-n4-s2-fh")
    pol.save(os.path.join(folder, "policy.npz"), env_id="Hopper-v5")
    rows = H.evaluate_runs(R.load_runs(out), log=lambda line: None)
    assert [r["algo"] for r in rows] == ["random", "expert", "wdail"]
    row = rows[2]
    assert 2.0 < rows[1]["speed"] < 4.0 and abs(rows[1]["torso_angle"]) < 0.2  # the expert hops upright
    ref = evaluate_policy("Hopper-v5", pol, H.EPISODES, seed=2 + 10_000)
    assert np.isclose(row["return_term"], ref["mean_return"]) and np.isclose(row["length_term"], ref["mean_length"])
    assert row["trained_fixed_horizon"] == 1 and row["critic_loss"] == "tanh_wd" and row["seed"] == 2
    assert 0.0 <= row["healthy_fraction"] <= 1.0 and 1 <= row["first_unhealthy"] <= 1000
    rand = rows[0]
    assert np.isclose(rand["score_term"], (rand["return_term"] - 19.00945479887507) / (3746.6485407160344 - 19.00945479887507))
    assert rand["score_fh"] == 0.0  # the random policy is the fixed-horizon zero by construction


def test_summary_and_figure_from_the_csv_round_trip(tmp_path):
    from wdail_np.io.files import read_csv, write_csv
    rows = [{"run": "random policy", "algo": "random", "reward_shape": None, "trained_fixed_horizon": None,
             "critic_loss": None, "seed": None, "score_term": 0.0, "score_fh": 0.0, "healthy_fraction": 0.02,
             "first_unhealthy": 17.0}]
    for fh in (0, 1):
        for seed, (a, b) in enumerate(((0.0, 0.8), (0.1, 0.6))):
            rows.append({"run": f"x{fh}{seed}", "algo": "wdail", "reward_shape": "linear", "trained_fixed_horizon": fh,
                         "critic_loss": "tanh_wd", "seed": seed, "score_term": a + fh, "score_fh": b,
                         "healthy_fraction": 0.3 + fh / 2, "first_unhealthy": 80.0, "speed": 2.0,
                         "torso_angle": -0.1})
    write_csv(str(tmp_path / "h.csv"), rows)
    summ = H.summarize(read_csv(str(tmp_path / "h.csv")))  # booleans survive the CSV as 0 / 1
    assert [(r["reward_shape"], r["trained_fixed_horizon"], r["n_seeds"]) for r in summ] == [("linear", False, 2),
                                                                                             ("linear", True, 2)]
    assert np.isclose(summ[1]["score_term"], 1.05) and summ[1]["score_term_seeds"] == [1.0, 1.1]
    assert np.isclose(summ[0]["healthy_fraction"], 0.3)
    fig = H.plot_horizons(rows, out=str(tmp_path / "h.png"))
    assert os.path.getsize(tmp_path / "h.png") > 10_000 and len(fig.axes) == 2
