"""``evaluate --policy`` on a demo file: the expert policy the file holds is scored, and the
command says so (the shipped files' experts can be watched and scored from the command line)."""
import json
from pathlib import Path

from wdail_np import cli
from wdail_np.experiments.evaluate_plot_demo import load_evaluated_policy

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "wdail_np" / "data"


def test_a_shipped_demo_file_is_scored_through_its_expert(capsys):
    path = DATA / "InvertedPendulum-v5.npz"
    code = cli.main(["evaluate", "--policy", str(path), "--episodes", "1"])
    out, err = capsys.readouterr()
    assert code == 0, err
    result = json.loads(out)
    assert result["policy_from"] == "the expert of a demo file" and result["env"] == "InvertedPendulum-v5"
    assert result["mean_return"] == 1000.0 and abs(result["normalized_score"] - 1.0) < 1e-9
    assert err.strip() == f"note: {path} is a demo file: evaluating the expert policy it holds (expert/...)"


def test_every_shipped_demo_file_holds_an_expert_of_its_task():
    for path in sorted(DATA.glob("*.npz")):
        pol, meta, expert = load_evaluated_policy(str(path))
        assert expert and meta["env_id"] == path.stem, path


def test_a_policy_file_is_still_a_policy(tmp_path):
    import numpy as np
    from wdail_np.rl.policy import GaussianPolicy
    GaussianPolicy(4, 1, hidden=(8,), rng=np.random.default_rng(0)).save(str(tmp_path / "policy.npz"),
                                                                        env_id="InvertedPendulum-v5")
    _, meta, expert = load_evaluated_policy(str(tmp_path / "policy.npz"))
    assert not expert and meta["env_id"] == "InvertedPendulum-v5"
