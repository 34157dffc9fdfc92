"""Results: finding and reading run folders (finished, unfinished, just started, broken), grouping
seeds, the aggregates and curves checked against numpy by hand, the figures with and without runs,
the experiments' commands against the sweep's own parser and grid, and the claims' verdicts."""
import os
import shlex

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from wdail_np.experiments import claims  # noqa: E402
from wdail_np.experiments import results as R  # noqa: E402
from wdail_np.experiments import grids as G  # noqa: E402
from wdail_np.experiments import figures as F  # noqa: E402
from wdail_np.cli import build_parser  # noqa: E402
from wdail_np.io.files import write_csv, write_json  # noqa: E402
from wdail_np.experiments.provenance import shipped_sha256  # noqa: E402
from wdail_np.experiments.sweep import grid, run_name  # noqa: E402


def fake_run(root, env, algo, shape, n, seed, scores, steps=None, finished=True, fh=False, critic_loss=None,
             config=True, lengths=None, demos_sha256="shipped", settings=None):
    """A run folder as train writes it: evaluations ``scores`` at ``steps`` (BC: env_steps 0), made from
    the shipped demo file unless ``demos_sha256`` names another (None: not recorded); ``settings``
    are further fields of its config.json."""
    folder = os.path.join(root, run_name(env, algo, shape, n, seed, fh))
    os.makedirs(folder, exist_ok=True)
    steps = steps if steps is not None else [50_000 * (i + 1) for i in range(len(scores))]
    if config:
        cfg = {"command": "train", "algo": algo, "env_id": env, "num_trajs": n, "seed": seed, "fixed_horizon": fh,
               "steps": 1_000_000, "reward_shape": shape or "exp"}
        if critic_loss:
            cfg["critic_loss"] = critic_loss
        if demos_sha256 is not None:
            cfg["demos_sha256"] = shipped_sha256(env) if demos_sha256 == "shipped" else demos_sha256
        cfg.update(settings or {})
        write_json(os.path.join(folder, "config.json"), cfg)
    rows = []
    for i, (s, x) in enumerate(zip(scores, steps)):
        rows.append({"iteration": i + 1, "env_steps": 0 if algo == "bc" else x, "eval_return": 100.0 * s,
                     "normalized_score": s, "train_episode_length": (lengths or [100.0] * len(scores))[i]})
        if algo != "bc":  # an iteration without evaluation between two evaluations
            rows.append({"iteration": i + 1, "env_steps": x + 2048, "eval_return": float("nan"),
                         "normalized_score": float("nan"), "train_episode_length": 50.0})
    if rows:
        write_csv(os.path.join(folder, "progress.csv"), rows)
    if finished:
        write_json(os.path.join(folder, "summary.json"),
                   {"algo": algo, "env": env, "reward_shape": "gail" if algo == "gail" else shape, "num_trajs": n,
                    "seed": seed, "fixed_horizon": fh, "final_normalized_score": scores[-1],
                    "best_normalized_score": max(scores)})
    return folder


@pytest.fixture
def root(tmp_path):
    r = str(tmp_path / "results")
    H, W = "Hopper-v5", "Walker2d-v5"
    fake_run(r, H, "wdail", "exp", 1, 0, [0.2, 0.9])
    fake_run(r, H, "wdail", "exp", 1, 1, [0.4, 0.7])
    fake_run(r, H, "wdail", "exp", 10, 0, [0.5, 0.95])
    fake_run(r, H, "wdail", "exp", 1, 2, [0.1], finished=False)              # unfinished: 1 of 2 evaluations
    fake_run(r.replace("results", "results_tanh"), H, "wdail", "exp", 1, 0, [0.3, 0.6], critic_loss="tanh_wd")
    fake_run(r, H, "wdail", "linear", 1, 0, [0.0, 0.02])
    fake_run(r, H, "wdail", "linear", 1, 0, [0.5, 0.9], fh=True)
    fake_run(r, H, "bc", None, 1, 0, [0.1, 0.15])
    fake_run(r, H, "gail", None, 1, 0, [0.3, 0.5])
    fake_run(r, W, "wdail", "sigmoid", 1, 0, [], finished=False)               # just started: config only
    fake_run(r, W, "wdail", "neg_exp", 1, 3, [0.05], config=False, finished=False, fh=True)  # no config.json
    broken = os.path.join(r, W, "wdail-exp-n1-s9")
    os.makedirs(broken)
    open(os.path.join(broken, "summary.json"), "w").write("{not json")
    return r


def test_a_folder_without_runs_gives_no_runs(tmp_path):
    assert R.load_runs(str(tmp_path / "missing")) == []
    assert R.aggregate([]) == [] and R.learning_curves([]) == []


def test_load_runs_reads_every_kind_of_folder(root):
    problems = []
    runs = R.load_runs(root, root.replace("results", "results_tanh"), problems=problems)
    assert len(runs) == 11 and len(problems) == 1 and problems[0][0].endswith("wdail-exp-n1-s9")
    by = {os.path.relpath(r.path, root): r for r in runs}
    r = by["Hopper-v5/wdail-exp-n1-s2"]
    assert not r.finished and r.final_score == 0.1 and r.env_steps == 52_048
    r = by["Walker2d-v5/wdail-sigmoid-n1-s0"]
    assert not r.finished and np.isnan(r.final_score) and r.rows == []
    r = by["Walker2d-v5/wdail-neg_exp-n1-s3-fh"]  # read from the folder's name
    assert (r.env, r.algo, r.reward_shape, r.num_trajs, r.seed, r.fixed_horizon) == ("Walker2d-v5", "wdail", "neg_exp",
                                                                                      1, 3, True)
    assert by["Hopper-v5/bc-n1-s0"].key == ("Hopper-v5", "bc", None, 1, False, None, None)
    assert by["Hopper-v5/gail-n1-s0"].key == ("Hopper-v5", "gail", "gail", 1, False, None, None)
    assert by["Hopper-v5/wdail-exp-n1-s0"].critic_loss == "wd"  # config without the field: the default
    assert by["Hopper-v5/wdail-exp-n1-s0"].reward_input == "raw"  # recorded before the option: the raw D


def test_select_and_group(root):
    runs = R.load_runs(root)
    assert {r.reward_shape for r in R.select(runs, algo="wdail", env=("Walker2d-v5",))} == {"sigmoid", "neg_exp"}
    groups = R.group_runs(R.select(runs, env="Hopper-v5"))
    assert [r.seed for r in groups[("Hopper-v5", "wdail", "exp", 1, False, "wd", "raw")]] == [0, 1, 2]
    assert list(groups)[0] == ("Hopper-v5", "wdail", "linear", 1, False, "wd", "raw")  # the paper's order of shapes


def test_aggregate_matches_numpy(root):
    table = {(r["env"], r["reward_shape"], r["num_trajs"], r["fixed_horizon"], r["critic_loss"]): r
             for r in R.aggregate(R.load_runs(root, root.replace("results", "results_tanh")))}
    row = table[("Hopper-v5", "exp", 1, False, "wd")]
    assert row["n_seeds"] == 2 and row["seeds"] == [0, 1] and row["n_running"] == 1
    assert row["final_mean"] == pytest.approx(np.mean([0.9, 0.7])) and row["final_std"] == pytest.approx(0.1)
    assert row["best_mean"] == pytest.approx(0.8) and row["final"] == "0.80 ± 0.10 (2 seeds; IQM 0.80 [0.70, 0.90])"
    assert row["final_iqm"] == pytest.approx(0.8) and row["final_iqm_ci95"] == pytest.approx([0.7, 0.9])
    assert table[("Hopper-v5", "exp", 1, False, "tanh_wd")]["label"] == "WDAIL exp [tanh_wd]"
    assert table[("Hopper-v5", "linear", 1, True, "wd")]["label"] == "WDAIL linear, fixed horizon"
    started = table[("Walker2d-v5", "sigmoid", 1, False, "wd")]
    assert started["n_seeds"] == 0 and started["final"] == "not yet measured" and np.isnan(started["final_mean"])


def test_learning_curves_on_a_common_grid(root):
    runs = R.select(R.load_runs(root), env="Hopper-v5", reward_shape="exp", num_trajs=1, critic_loss="wd")
    (c,) = R.learning_curves(runs)
    np.testing.assert_array_equal(c["steps"], [50_000, 100_000])
    np.testing.assert_array_equal(c["n"], [3, 2])  # the unfinished seed stops at its last evaluation
    np.testing.assert_allclose(c["mean"], [np.mean([0.2, 0.4, 0.1]), 0.8])
    np.testing.assert_allclose(c["std"], [np.std([0.2, 0.4, 0.1]), 0.1])
    # an explicit grid interpolates inside each seed's range only
    (c,) = R.learning_curves(runs, grid=[75_000, 200_000])
    np.testing.assert_allclose(c["mean"], [np.mean([0.55, 0.55])])
    assert c["steps"].tolist() == [75_000] and c["n"].tolist() == [2]
    # any progress.csv column; every row counts, evaluated or not
    (c,) = R.learning_curves(runs, column="train_episode_length")
    assert c["steps"].size == 4 and set(c["mean"]) == {100.0, 50.0}
    (bc,) = R.learning_curves(R.select(R.load_runs(root), algo="bc"))
    assert bc["steps"].size == 0 and bc["flat"] == pytest.approx(0.15)


def _texts(fig):
    return [t.get_text() for ax in fig.axes for t in ax.texts]


@pytest.mark.slow
@pytest.mark.parametrize("plot", [F.plot_score_vs_trajs, F.plot_learning_curves, F.plot_shape_bars])
def test_figures_with_and_without_runs(root, tmp_path, plot):
    out = str(tmp_path / "figs" / "f.png")
    fig, table = plot(R.load_runs(root), title="t", out=out)
    assert os.path.getsize(out) > 0 and len(fig.axes) == 4  # three tasks and the legend panel
    assert "no runs yet" in _texts(fig)  # HalfCheetah has none
    labels = fig.axes[-1].get_legend().get_texts()
    assert labels and table and all(r["env"] in G.TASKS for r in table)
    plt.close(fig)
    fig, table = plot([])
    assert table == [] and _texts(fig).count("no runs yet") == 3  # one per task panel
    plt.close(fig)


def test_figure_tables_are_what_was_drawn(root):
    runs = R.load_runs(root)
    fig, table = F.plot_score_vs_trajs(runs)
    assert all(r["n_seeds"] > 0 for r in table) and {r["algo"] for r in table} == {"wdail", "gail", "bc"}
    plt.close(fig)
    fig, table = F.plot_shape_bars(runs, envs=("Hopper-v5",))
    assert {r["reward_shape"] for r in table} == {"exp", "linear"} and len(fig.axes) == 2
    plt.close(fig)


def test_colours_tell_series_apart():
    """Each shape / algorithm its own hue in the grids' loss; the other loss and a fixed horizon
    are shifted versions of it, so no two series of a figure share a colour."""
    base = {"algo": "wdail", "fixed_horizon": False, "critic_loss": "tanh_wd"}
    rows = [dict(base, reward_shape=s) for s in R.PAPER_SHAPES]
    rows += [dict(base, reward_shape="exp", critic_loss="wd"), dict(base, reward_shape="exp", fixed_horizon=True)]
    rows += [{"algo": a, "reward_shape": None, "fixed_horizon": False, "critic_loss": None} for a in ("gail", "bc")]
    colours = [F._color(r) for r in rows]
    assert len(set(colours)) == len(rows)
    from matplotlib.colors import to_rgb
    assert colours[0] == to_rgb("C0")  # the grids' loss keeps the plain hue


def test_experiments_are_valid_sweep_commands():
    parser = build_parser()
    sizes = {"exp1_reward_shapes": 72, "exp2_algorithms": 60, "exp3_survival_bias": 21}  # 12 and 3 borrowed
    for name, e in G.EXPERIMENTS.items():
        total = 0
        for cmd, g in zip(e["commands"], e["grids"]):
            argv = shlex.split(cmd)
            assert argv[:4] == ["python", "-m", "wdail_np", "sweep"]
            a = parser.parse_args(argv[3:])
            assert a.out == f"wdail_np/results/{e['folder']}" and a.steps == 1_000_000 and a.jobs == 2
            assert (tuple(a.envs), tuple(a.shapes), tuple(a.seeds)) == (tuple(g["envs"]), tuple(g["shapes"]),
                                                                       tuple(g["seeds"]))
            assert a.fixed_horizon == g.get("fixed_horizon", False)
            assert a.critic_loss == g.get("critic_loss")
            assert a.critic_loss == ("tanh_wd" if "wdail" in a.algos else None)  # every WDAIL grid: one loss
            total += len(grid(a.envs, a.algos, a.shapes, a.num_trajs, a.seeds, a.steps, a.out,
                              fixed_horizon=a.fixed_horizon))
        assert total == sizes[name], name
    g = G.EXPERIMENTS["exp1_reward_shapes"]["grids"][0]
    assert set(g["shapes"]) == set(R.PAPER_SHAPES) and g["num_trajs"] == (1, 10) and g["seeds"] == (0, 1)
    # Exp. 2 = GAIL, BC and WDAIL exp at 1, 5, 10 and 50 trajectories, once its borrowed runs are counted
    cells = {(a, n) for g in G.EXPERIMENTS["exp2_algorithms"]["grids"] for a in g["algos"] for n in g["num_trajs"]}
    (other, crit), = G.EXPERIMENTS["exp2_algorithms"]["borrows"].items()
    g1 = G.EXPERIMENTS[other]["grids"][0]
    cells |= {("wdail", n) for n in crit["num_trajs"] if n in g1["num_trajs"] and crit["reward_shape"] in g1["shapes"]}
    assert cells == {(a, n) for a in ("wdail", "gail", "bc") for n in (1, 5, 10, 50)}
    assert all(g["seeds"] == g1["seeds"] for g in G.EXPERIMENTS["exp2_algorithms"]["grids"])
    # Exp. 3 = 4 shapes x terminating / fixed horizon x 3 seeds, the terminating exp runs borrowed
    e3 = G.EXPERIMENTS["exp3_survival_bias"]
    cells = {(s, g.get("fixed_horizon", False), seed) for g in e3["grids"] for s in g["shapes"] for seed in g["seeds"]}
    (other, crit), = e3["borrows"].items()
    assert other == "wdail_exp_tanh" and crit["fixed_horizon"] is False and crit["critic_loss"] == "tanh_wd"
    cells |= {(crit["reward_shape"], False, seed) for seed in (0, 1, 2)}
    assert cells == {(s, fh, seed) for s in G.EXP3_SHAPES for fh in (False, True) for seed in (0, 1, 2)}


def test_load_experiment_borrows(tmp_path):
    root = str(tmp_path)
    e1 = G.experiment_dir("exp1_reward_shapes", root)
    fake_run(e1, "Hopper-v5", "wdail", "exp", 1, 0, [0.5], critic_loss="tanh_wd")
    fake_run(e1, "Hopper-v5", "wdail", "linear", 1, 0, [0.5], critic_loss="tanh_wd")
    fake_run(e1, "Walker2d-v5", "wdail", "exp", 1, 0, [0.5])  # the other loss: not borrowed
    fake_run(G.experiment_dir("exp2_algorithms", root), "Hopper-v5", "gail", None, 1, 0, [0.5])
    runs = R.load_experiment("exp2_algorithms", root)
    assert sorted((r.algo, r.reward_shape) for r in runs) == [("gail", "gail"), ("wdail", "exp")]
    assert len(R.load_experiment("exp1_reward_shapes", root)) == 3
    # Exp. 3 borrows the terminating Hopper exp runs of wdail_exp_tanh, nothing else of it
    other = os.path.join(root, "wdail_exp_tanh")
    for env in ("Hopper-v5", "Walker2d-v5"):
        fake_run(other, env, "wdail", "exp", 4, 0, [0.9], critic_loss="tanh_wd")
    fake_run(other, "Hopper-v5", "wdail", "exp", 1, 0, [0.9], critic_loss="tanh_wd")
    fake_run(G.experiment_dir("exp3_survival_bias", root), "Hopper-v5", "wdail", "linear", 4, 0, [0.0],
             critic_loss="tanh_wd")
    runs = R.load_experiment("exp3_survival_bias", root)
    assert sorted((r.env, r.reward_shape, r.num_trajs) for r in runs) == [("Hopper-v5", "exp", 4),
                                                                          ("Hopper-v5", "linear", 4)]
    assert G.experiment_status("exp2_algorithms", root)["finished"] == 1  # borrowed runs count where they live


def test_experiment_status_counts_runs(tmp_path):
    root = str(tmp_path)
    out = G.experiment_dir("exp3_survival_bias", root)
    fake_run(out, "Hopper-v5", "wdail", "exp", 4, 0, [0.5])
    fake_run(out, "Hopper-v5", "wdail", "neg_exp", 4, 1, [0.5], fh=True, finished=False)
    fake_run(out, "Hopper-v5", "wdail", "exp", 1, 0, [0.5])  # not part of the grid
    fake_run(out, "Hopper-v5", "wdail", "linear", 4, 0, [0.5])
    fake_run(out, "Hopper-v5", "wdail", "linear", 4, 1, [0.5], demos_sha256="0" * 64)  # from an older demo file
    assert G.experiment_status("exp3_survival_bias", root) == {"expected": 21, "finished": 1, "stale": 1,
                                                               "running": 1, "missing": 18}


def test_format_table():
    text = R.format_table([{"a": 0.5, "b": None, "c": [1, 2.0]}, {"a": float("nan"), "b": "x"}], ["a", "b", "c"])
    lines = text.splitlines()
    assert lines[0].split() == ["a", "b", "c"] and lines[2].split() == ["0.500", "-", "1", "2.000"]
    assert lines[3].split() == ["-", "x", "-"]


# ---------------------------------------------------------------------------------------------
# claims
# ---------------------------------------------------------------------------------------------
def _verdicts(runs, complete=()):
    return {c["id"]: c for c in claims.check_claims(runs, complete_experiments=complete)}


def _unanimous(c, agree=True, complete=False):
    """Every cell of claim c agrees (or, agree=False, none does), and the verdict says so."""
    n = len(c["cells"])
    word = f"{'confirmed' if agree else 'not confirmed'} ({n if agree else 0} of {n} cells agree"
    return n > 0 and all(ok == agree for _, ok in c["cells"]) and c["verdict"] == word + ("" if complete else ", so far") + ")"


def test_no_runs_no_numbers():
    for c in claims.check_claims([]):
        assert c["verdict"] == "not yet measured" and c["cells"] == [] and c["measured"] == "no runs yet"


def horizon_row(shape, fh, seed, score_term, score_fh, loss="tanh_wd"):
    """A row of Exp. 3's horizons.csv."""
    return {"run": f"{shape}{fh}{seed}", "algo": "wdail", "reward_shape": shape, "trained_fixed_horizon": fh,
            "critic_loss": loss, "seed": seed, "score_term": score_term, "score_fh": score_fh,
            "healthy_fraction": 0.5, "first_unhealthy": 80.0, "speed": 2.0, "torso_angle": -0.1}


def test_claim_verdicts(tmp_path):
    r = str(tmp_path)
    for s in (0, 1):
        fake_run(r, "Hopper-v5", "wdail", "exp", 1, s, [0.5, 0.9])         # C1 agrees
        fake_run(r, "Walker2d-v5", "wdail", "sigmoid", 1, s, [0.1, 0.3])   # C1 disagrees
        fake_run(r, "Hopper-v5", "wdail", "linear", 1, s, [0.0, 0.05])      # C2 agrees
        fake_run(r, "Hopper-v5", "wdail", "log_sigmoid", 1, s, [0.0, 0.5])  # C2 disagrees; C4: 0.5 vs 0.05
        fake_run(r, "Hopper-v5", "wdail", "linear", 1, s, [0.5, 0.6], fh=True)  # C9: lifted by 0.55
    v = _verdicts(R.load_runs(r))
    assert v["C1"]["verdict"] == "partly (1 of 2 cells agree, so far)"
    assert v["C2"]["verdict"] == "partly (1 of 2 cells agree, so far)"
    assert _unanimous(v["C4"], agree=False) and "0.50 vs linear 0.05" in v["C4"]["measured"]
    assert v["C5"]["verdict"] == "partly (1 of 2 cells agree, so far)"  # exp reaches 0.8 at 100k, sigmoid never
    assert "2 of 2 seeds reach 0.8" in v["C5"]["measured"] and "first at 100k" in v["C5"]["measured"]
    assert v["C9"]["verdict"] == "not yet measured"  # C9 reads both evaluations (horizons.csv), not train's alone
    hz = [horizon_row("linear", fh, s, term, fixed) for s in (0, 1)
          for fh, term, fixed in ((0, 0.0, 0.1), (1, 0.05, 0.6))]
    hz += [horizon_row("neg_exp", fh, 0, term, fixed) for fh, term, fixed in ((0, 0.0, 0.05), (1, 0.0, 0.2))]
    hz += [horizon_row("exp", fh, 0, 1.0, 0.9) for fh in (0, 1)]  # a positive shape: not a C9 cell
    c9 = claims.check_claims(R.load_runs(r), hz)[8]
    assert c9["verdict"] == "partly (1 of 2 cells agree, so far)", c9  # linear lifted 0.0 -> 0.6, neg_exp only 0.2
    assert "linear 4 traj [tanh_wd]: trained and evaluated with termination 0.00, with a fixed horizon 0.60" in c9["measured"]
    for cid in ("C3", "C6", "C7", "C8"):
        assert v[cid]["verdict"] == "not yet measured", cid
    # "so far" goes once every grid a claim reads is complete (C5 reads Exp. 2 too)
    done = _verdicts(R.load_runs(r), complete=["exp1_reward_shapes"])
    assert done["C1"]["verdict"] == "partly (1 of 2 cells agree)" and _unanimous(done["C4"], False, complete=True)
    assert done["C5"]["verdict"] == "partly (1 of 2 cells agree, so far)"


def test_algorithm_claims(tmp_path):
    r = str(tmp_path)
    for env in ("Hopper-v5", "Walker2d-v5"):
        for n, (w, g, b) in {1: (0.9, 0.6, 0.1), 5: (0.9, 0.97, 0.4), 50: (0.92, 0.9, 0.85)}.items():
            fake_run(r, env, "wdail", "exp", n, 0, [w])
            fake_run(r, env, "gail", None, n, 0, [g])
            fake_run(r, env, "bc", None, n, 0, [b])
    v = _verdicts(R.load_runs(r))
    assert v["C6"]["verdict"] == "partly (2 of 4 cells agree, so far)"  # at 5 trajectories GAIL beats WDAIL
    tie = r + "_tie"  # GAIL ahead by 0.02 on average, within the seeds' spread: within noise, not against WDAIL ≥ GAIL
    for algo, scores in (("wdail", (0.93, 0.97)), ("gail", (0.95, 0.99)), ("bc", (0.1, 0.12))):
        for seed, score in enumerate(scores):
            fake_run(tie, "Hopper-v5", algo, "exp" if algo == "wdail" else None, 1, seed, [score])
    c6 = _verdicts(R.load_runs(tie))["C6"]
    assert _unanimous(c6) and "WDAIL−GAIL [-0.06, +0.02] within noise" in c6["measured"]
    apart = r + "_apart"  # the same means, seeds that do not overlap: GAIL ahead beyond the interval
    for algo, scores in (("wdail", (0.94, 0.96)), ("gail", (0.98, 0.98)), ("bc", (0.1, 0.12))):
        for seed, score in enumerate(scores):
            fake_run(apart, "Hopper-v5", algo, "exp" if algo == "wdail" else None, 1, seed, [score])
    assert _verdicts(R.load_runs(apart))["C6"]["verdict"].startswith("not confirmed")
    assert _unanimous(v["C7"])
    assert _unanimous(v["C8"])  # 0.9 .. 0.92
    # the other critic loss is a cell of its own, never mixed into the first one's means
    fake_run(r + "_tanh", "Hopper-v5", "wdail", "exp", 1, 0, [0.3], critic_loss="tanh_wd")
    v = _verdicts(R.load_runs(r, r + "_tanh"))
    assert v["C6"]["verdict"] == "partly (2 of 5 cells agree, so far)"
    assert "WDAIL [tanh_wd] 0.30, GAIL 0.60" in v["C6"]["measured"] and "WDAIL [wd] 0.90" in v["C6"]["measured"]
    assert _unanimous(v["C8"]) and len(v["C8"]["cells"]) == 2  # tanh_wd: one size only
    unfinished = R.load_runs(r)
    for run in unfinished:
        run.finished = False
    assert all(c["verdict"] == "not yet measured" for c in claims.check_claims(unfinished))


def test_runs_are_pooled_only_when_made_from_the_shipped_demo_file(tmp_path):
    import hashlib
    r = str(tmp_path / "results")
    H = "Hopper-v5"
    shipped = hashlib.sha256(open(os.path.join(G.RESULTS_DIR, "..", "data", f"{H}.npz"), "rb").read()).hexdigest()
    assert shipped_sha256(H) == shipped and shipped_sha256("Ant-v5") is None  # none ships for Ant
    fake_run(r, H, "wdail", "exp", 1, 0, [0.9])
    fake_run(r, H, "wdail", "exp", 1, 1, [0.1], demos_sha256="0" * 64)  # an earlier version of the file
    fake_run(r, H, "wdail", "exp", 1, 2, [0.2], demos_sha256=None)      # recorded before the sha256 was
    everything = R.load_runs(r)
    assert [x.seed for x in everything] == [0, 1, 2]  # reading alone keeps every run, with its sha256
    assert [x.demos_sha256 for x in everything] == [shipped, "0" * 64, None]
    assert [R.on_shipped_data(x) for x in everything] == [True, False, False]
    left = []
    kept = R.load_runs(r, left_out=left)
    assert [x.seed for x in kept] == [0] and sorted(x.seed for x in left) == [1, 2]
    assert R.aggregate(kept)[0]["final_scores"] == [0.9]
    text = R.left_out_summary(left + left[:1])  # a run read twice (a borrowed one) counts once
    assert text.startswith("2 runs left out of every table, figure and claim (Hopper-v5: 2)") and "1 recorded no" in text
    assert R.left_out_summary([]).startswith("Every run was made from the demo files shipped now")
    left = []
    assert [x.seed for x in R.load_experiment("exp1_reward_shapes", str(tmp_path / "none"), left_out=left)] == []


def test_plot_of_a_folder_that_is_no_run_names_the_folder(tmp_path, capsys):
    """Found by the fuzz test: the refusal said what was missing but not of which folder."""
    from wdail_np.cli import main as cli_main
    folder = tmp_path / "folder"
    (folder / "sub").mkdir(parents=True)  # a folder, with something in it, but no run's files
    with pytest.raises(ValueError, match="folder.*not a run folder"):
        R.load_run(str(folder))
    assert cli_main(["plot", str(folder), "--out", str(tmp_path / "fig.png")]) != 0
    line = capsys.readouterr().err.strip().splitlines()[-1]
    assert str(folder) in line and "not a run folder" in line, line
    assert not (tmp_path / "fig.png").exists()


def test_an_experiment_is_complete_only_with_the_experiments_it_borrows_from(monkeypatch):
    """Exp. 2's own grid finished while Exp. 1, whose WDAIL runs it borrows, was not: its claims (C6,
    C8 read WDAIL at 1 and 10 trajectories) lost their 'so far' too early."""
    done = {"exp1_reward_shapes": False, "exp2_algorithms": True, "exp3_survival_bias": True}
    monkeypatch.setattr(G, "experiment_status", lambda name, root=None: {"expected": 2, "finished": 2 if done[name] else 1})
    assert "exp1_reward_shapes" in G.EXPERIMENTS["exp2_algorithms"]["borrows"]
    assert not G.experiment_complete("exp2_algorithms")
    assert G.experiment_complete("exp3_survival_bias")  # borrows from wdail_exp_tanh, which has no grid
    done["exp1_reward_shapes"] = True
    assert G.experiment_complete("exp2_algorithms") and G.experiment_complete("exp1_reward_shapes")
