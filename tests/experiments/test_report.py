"""``python -m wdail_np report``: figures and the claims file from run folders (fake ones here)."""
import os

import pytest

import matplotlib

matplotlib.use("Agg")

from wdail_np.experiments import claims, report  # noqa: E402
from wdail_np.experiments import results as R  # noqa: E402
from wdail_np.experiments import grids as G  # noqa: E402
from wdail_np.cli import main as cli_main  # noqa: E402

from test_results_io import fake_run  # noqa: E402


def test_verdict_words():
    assert claims.verdict([], True) == "not yet measured"
    assert claims.verdict([("a", True), ("b", True)], True) == "confirmed (2 of 2 cells agree)"
    assert claims.verdict([("a", False)]) == "not confirmed (0 of 1 cells agree, so far)"
    assert claims.verdict([("a", True), ("b", False)], False) == "partly (1 of 2 cells agree, so far)"


def test_report_on_empty_results(tmp_path):
    text = report.claims_markdown(str(tmp_path))
    assert text.count("| not yet measured | — | not measured |") == 9  # nothing measured, nothing filled in
    assert "0 of 72" in text and "0 of 60" in text and "0 of 21" in text


def test_report_splits_the_two_losses(tmp_path):
    root = str(tmp_path)
    e3 = G.experiment_dir("exp3_survival_bias", root)
    for s in (0, 1):  # the authors' loss: linear falls with termination, is lifted without
        fake_run(e3, "Hopper-v5", "wdail", "linear", 4, s, [0.0], critic_loss="tanh_wd")
        fake_run(e3, "Hopper-v5", "wdail", "linear", 4, s, [0.7], fh=True, critic_loss="tanh_wd")
    from test_results_io import horizon_row
    from wdail_np.io.files import write_csv
    write_csv(os.path.join(e3, "horizons.csv"), [horizon_row("linear", fh, s, 0.0 + 0.02 * fh, 0.1 + 0.6 * fh)
                                                 for s in (0, 1) for fh in (0, 1)])
    # the paper's loss, in its own folder: exp fails on Hopper
    fake_run(os.path.join(root, "wdail_exp"), "Hopper-v5", "wdail", "exp", 4, 0, [0.02])
    fake_run(os.path.join(root, "exp3_survival_bias_wd"), "Hopper-v5", "wdail", "exp", 4, 0, [0.02])  # the same run
    authors, paper = report.all_runs(root)
    assert len(paper) == 1  # counted once
    assert {r.critic_loss for r in authors} == {"tanh_wd"} and {r.critic_loss for r in paper} == {"wd"}
    text = report.claims_markdown(root)
    rows = {line.split(" | ")[0].strip("| "): line for line in text.splitlines() if line.startswith("| C")}
    assert ("| confirmed (1 of 1 cells agree, so far) | ✓ Hopper linear 4 traj: 0.00 with termination, 0.70 "
            "without | not measured |") in rows["C9"]  # lifted 0.0 -> 0.7
    assert "| `tanh_wd` | linear | fixed horizon | 2 | 0.02 (0.02, 0.02) | 0.70 (0.70, 0.70) |" in text
    assert "| confirmed (1 of 1 cells agree, so far) | ✓ Hopper: linear, 4 traj: 0.00 | not measured |" in rows["C2"]
    assert rows["C1"].endswith("| not yet measured | — | not confirmed (0 of 1 cells agree, so far) |")
    assert "4 of 21" in text
    assert ("- agrees: Hopper linear 4 traj [tanh_wd]: trained and evaluated with termination 0.00, with a fixed "
            "horizon 0.70 (that policy with termination: 0.02; 2 seeds)") in text


@pytest.mark.slow
def test_report_command_writes_every_figure(tmp_path, monkeypatch):
    root = tmp_path / "results"
    fake_run(G.experiment_dir("exp1_reward_shapes", str(root)), "Hopper-v5", "wdail", "exp", 1, 0, [0.5, 0.9],
             critic_loss="tanh_wd")
    monkeypatch.setattr(G, "RESULTS_DIR", str(root))
    written = report.draw_figures(str(tmp_path / "fig"), str(root))
    assert sorted(os.path.basename(p) for p in written) == sorted(
        ["fig2_exp1_shapes.png", "exp1_shape_bars.png", "fig3_exp1_curves.png", "fig4_exp2.png",
         "fig5_exp2_curves.png", "exp3_survival_bias.png", "exp3_episode_length.png"])
    assert all(os.path.getsize(p) > 10_000 for p in written)
    claims_md = tmp_path / "claims.md"
    assert cli_main(["report", "--figures", str(tmp_path / "fig2"), "--claims", str(claims_md)]) == 0
    assert len(os.listdir(tmp_path / "fig2")) == 7 and "WDAIL exp [tanh_wd], 1 traj: 0.90" in claims_md.read_text()


def test_duplicate_runs_count_once_and_the_finished_copy_wins(tmp_path):
    root = str(tmp_path)
    fake_run(G.experiment_dir("exp1_reward_shapes", root), "Hopper-v5", "wdail", "exp", 1, 0, [0.3],
             critic_loss="tanh_wd", finished=False)  # still running in the grid
    fake_run(os.path.join(root, "wdail_exp_tanh"), "Hopper-v5", "wdail", "exp", 1, 0, [0.9], critic_loss="tanh_wd")
    authors, _ = report.all_runs(root)
    assert len(authors) == 1 and authors[0].finished and authors[0].final_score == 0.9


def test_brief_puts_disagreeing_cells_first_in_short_form():
    cells = [("Hopper-v5: WDAIL exp [tanh_wd], 1 traj: 1.00 ± 0.00 (3 seeds)", True),
             ("HalfCheetah-v5: WDAIL exp [tanh_wd], 4 traj: 2 of 3 seeds reach 0.8 within 1M steps (first at 301k)", False)]
    assert report.brief(cells) == "✗ HalfCheetah: exp, 4 traj: 2/3 seeds reach 0.8; ✓ Hopper: exp, 1 traj: 1.00"
    assert report.brief(cells, show=1).endswith("; … 1 more") and report.brief([]) == "—"


def test_score_table_has_a_row_per_configuration_and_a_column_per_task(tmp_path):
    root = str(tmp_path)
    for s, v in ((0, 0.9), (1, 0.7)):
        fake_run(root, "Hopper-v5", "wdail", "exp", 1, s, [v], critic_loss="tanh_wd")
    fake_run(root, "HalfCheetah-v5", "gail", None, 5, 0, [0.5])
    fake_run(root, "HalfCheetah-v5", "gail", None, 10, 0, [0.4], finished=False)  # not counted
    lines = report.score_table_markdown(R.load_runs(root))
    assert lines[0] == "| configuration | trajectories | Hopper-v5 | Walker2d-v5 | HalfCheetah-v5 |"
    assert "| WDAIL exp [tanh_wd] | 1 | **0.80** (0.90, 0.70) | … | … |" in lines
    assert "| GAIL | 5 | … | … | **0.50** (0.50) |" in lines and len(lines) == 4


def test_fill_readme_replaces_only_the_marked_blocks(tmp_path):
    """--readme copies the claims file's tables into the README's blocks; the prose around them and a
    block's neighbours stay as they were; a broken or missing block is refused with the file unchanged."""
    root = str(tmp_path / "results")
    fake_run(G.experiment_dir("exp1_reward_shapes", root), "Hopper-v5", "wdail", "exp", 1, 0, [0.5, 0.9],
             critic_loss="tanh_wd")
    md = report.claims_markdown(root)
    readme = tmp_path / "README.md"
    readme.write_text("# t\n\nprose before\n<!-- exp1:start -->\nold table\n<!-- exp1:end -->\nprose between\n"
                      "<!-- status:start -->\n<!-- status:end -->\nprose after\n")
    assert report.fill_readme(str(readme), md) == ["status", "exp1"]
    text = readme.read_text()
    assert "old table" not in text and "| WDAIL exp [tanh_wd] | 1 | **0.90** (0.90) | … | … |" in text
    assert text.startswith("# t\n\nprose before\n<!-- exp1:start -->\n| configuration |")
    assert "<!-- exp1:end -->\nprose between\n<!-- status:start -->\nProgress of the grids" in text
    assert "| C1 |" in text and text.endswith("<!-- status:end -->\nprose after\n")
    assert report.fill_readme(str(readme), md) == ["status", "exp1"] and readme.read_text() == text  # idempotent
    for broken in ("no blocks at all\n", "<!-- exp2:start -->\nnever closed\n", "<!-- exp2:end -->\n<!-- exp2:start -->\n"):
        readme.write_text(broken)
        with pytest.raises(ValueError, match="block"):
            report.fill_readme(str(readme), md)
        assert readme.read_text() == broken


def test_bc_on_every_pair_is_reported_beside_the_claims_not_in_them(tmp_path):
    root = str(tmp_path)
    assert "Supplementary" not in report.claims_markdown(root)  # no folder, no section
    fake_run(os.path.join(root, report.BC_EVERY_PAIR), "Walker2d-v5", "bc", None, 50, 0, [0.7])
    fake_run(G.experiment_dir("exp2_algorithms", root), "Walker2d-v5", "bc", None, 50, 0, [0.1])
    fake_run(G.experiment_dir("exp2_algorithms", root), "Walker2d-v5", "bc", None, 1, 0, [0.0])
    text = report.claims_markdown(root)
    section = text.split("## Supplementary: BC on every expert pair")[1].split("## ")[0]
    assert "| BC | 50 | … | **0.70** (0.70) | … |" in section
    assert "Walker2d: BC 1 traj 0.00, 50 traj 0.10" in text  # C7 reads Experiment 2's run only


def test_report_leaves_out_runs_made_from_another_demo_file(tmp_path):
    root = str(tmp_path)
    exp1 = G.experiment_dir("exp1_reward_shapes", root)
    for seed in (0, 1):
        fake_run(exp1, "Hopper-v5", "wdail", "exp", 1, seed, [1.0], critic_loss=G.LOSS)
    fake_run(exp1, "Walker2d-v5", "wdail", "exp", 1, 0, [0.1], critic_loss=G.LOSS, demos_sha256="f" * 64)
    left = []
    authors, _ = report.all_runs(root, left)
    assert [(r.env, r.seed) for r in authors] == [("Hopper-v5", 0), ("Hopper-v5", 1)]
    assert [(r.env, r.seed) for r in left] == [("Walker2d-v5", 0)]
    text = report.claims_markdown(root)
    assert "1 run left out of every table, figure and claim (Walker2d-v5: 1)" in text
    exp1_table = report._section(text, "Experiment 1: final scores")
    assert "**1.00** (1.00, 1.00)" in exp1_table and "0.10" not in exp1_table


def test_raw_d_table_and_figures_read_only_the_shipped_file_runs(tmp_path):
    """``wdail_exp/`` and ``wdail_exp_tanh/``: a cell of runs made from an earlier demo file is shown as
    to be run again, never with their scores; a figure is drawn only where a shipped-file run exists."""
    root = str(tmp_path)
    for s, v in ((0, 0.98), (1, 0.02), (2, 0.03)):
        fake_run(os.path.join(root, "wdail_exp"), "Hopper-v5", "wdail", "exp", 4, s, [0.5, v], critic_loss="wd")
    for s in (0, 1):
        fake_run(os.path.join(root, "wdail_exp_tanh"), "Walker2d-v5", "wdail", "exp", 1, s, [0.77],
                 critic_loss="tanh_wd", demos_sha256="f" * 64)
    lines = report.raw_d_markdown(root)
    assert len(lines) == 2 + 2 * 2 * 3  # header + every loss, count and task
    assert "| `wd` | 4 | Hopper-v5 | 3 | 0.98, 0.02, 0.03 | **0.34** ± 0.45 | 0.66 |" in lines
    assert "| `tanh_wd` | 1 | Walker2d-v5 | 0 | 2 made from an earlier demo file, to run again | – | – |" in lines
    assert "| `wd` | 1 | HalfCheetah-v5 | 0 | not run | – | – |" in lines and "0.77" not in "\n".join(lines)
    md = report.claims_markdown(root)
    assert report.README_BLOCKS["raw_d"](md).splitlines() == lines
    written = report.draw_raw_d_figures(str(tmp_path / "fig"), root)
    assert [os.path.basename(p) for p in written] == ["wdail_exp_n4_Hopper-v5.png"]
    assert os.path.getsize(written[0]) > 10_000
