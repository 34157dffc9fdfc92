"""The experiments' grids: where their runs live and the exact sweep commands that make them.

Where the results live (``RESULTS_DIR`` = ``wdail_np/results/``)
----------------------------------------------------------------
``python -m wdail_np sweep ... --out DIR`` writes one folder per run,
``DIR/<env>/<algo>[-<shape>]-n<num_trajs>-s<seed>[-fh]/``, holding ``config.json`` (from the start),
``progress.csv`` (a row per iteration, rewritten as the run goes) and ``summary.json`` (once it has
finished). The folders of the paper's experiments and the benchmark:

    folder                    what                                                     paper
    wdail_exp/                WDAIL, shape exp, the paper's critic loss (``wd``),      (authors' default
                              4 trajectories, seeds 0-2, Hopper/Walker2d/HalfCheetah    setting)
    wdail_exp_tanh/           the same with --critic-loss tanh_wd (the authors' code)
    exp1_reward_shapes/       Experiment 1: the six shapes x 3 tasks x {1, 10} traj.   Fig. 2 and 3
    exp2_algorithms/          Experiment 2: WDAIL (exp), GAIL, BC x {1, 5, 10, 50}     Fig. 4 and 5
    exp3_survival_bias/       Experiment 3: Hopper, linear / log_sigmoid / neg_exp /   beyond the paper
                              exp, with and without --fixed-horizon (no termination)
    exp3_survival_bias_wd/    Exp. 3's first 6 runs, made with the paper's loss ``wd``  (supplementary)
    bc_every_pair/            Exp. 2's BC with --subsample 1 (every expert pair)      (supplementary)

Which critic loss: the WDAIL runs of Exp. 1-3 use ``--critic-loss tanh_wd``, the loss of the
authors' code, which produced the paper's figures. With the loss as the paper writes it (``wd``)
Hopper fails on most seeds whatever the shape (the critic's gap grows until e^D is a sparse
reward; the scores are in the results book's "Before the default: the raw D"), so a shape
comparison on 2 seeds would measure that failure, not the shapes. ``wdail_exp`` vs
``wdail_exp_tanh`` keeps the comparison of the two losses.

The paper's figures, counted in the order of ``paper/wdail-paper.tex``: Fig. 1 the reward shapes,
Fig. 2 / Fig. 4 the normalised score against the number of trajectories (Exp. 1 / Exp. 2),
Fig. 3 / Fig. 5 the learning curves. Each figure has one panel per task and a fourth panel for the
legend; the functions below draw the same layout.

``EXPERIMENTS`` holds the exact sweep commands of Exp. 1-3 (run them from the repository root;
each is resumable, so re-running one continues an unfinished grid). ``python -m wdail_np grids``
prints them with how far each grid has got. Exp. 2 borrows WDAIL exp at 1 and 10 trajectories from
Exp. 1, and Exp. 3 its terminating exp runs from ``wdail_exp_tanh``, instead of running the same
command twice; ``load_experiment(name)`` returns an experiment's runs, borrowed ones included.
"""
from __future__ import annotations

import os

from ..imitation.rewards import PAPER_SHAPES
from .sweep import command_line, grid, is_done, stale

RESULTS_DIR = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "results")
TASKS = ("Hopper-v5", "Walker2d-v5", "HalfCheetah-v5")


# ---------------------------------------------------------------------------------------------
# The experiments' grids
# ---------------------------------------------------------------------------------------------
def sweep_command(out: str, envs, algos, shapes, num_trajs, seeds, steps: int = 1_000_000,
                  fixed_horizon: bool = False, jobs: int = 2, critic_loss: str | None = None,
                  reward_input: str | None = None, subsample: int | None = None,
                  critic_epochs: int | None = None, obs_norm: str | None = None, num_envs: int | None = None) -> str:
    """The ``python -m wdail_np sweep`` command line of one grid."""
    return command_line(envs, algos, shapes, num_trajs, seeds, steps, jobs, out, subsample=subsample,
                        fixed_horizon=fixed_horizon, critic_loss=critic_loss, reward_input=reward_input,
                        critic_epochs=critic_epochs, obs_norm=obs_norm, num_envs=num_envs)


def _experiment(title, paper, folder, grids, note, borrows=None):
    """``borrows``: {folder under RESULTS_DIR: select() criteria} of runs made by the same command elsewhere."""
    out = f"wdail_np/results/{folder}"
    return {"title": title, "paper": paper, "folder": folder, "grids": grids, "note": note,
            "borrows": borrows or {}, "commands": [sweep_command(out, **g) for g in grids]}


LOSS = "tanh_wd"  # the WDAIL runs of Exp. 1-3 (see the module docstring for why)
RAW = "raw"  # and they shape the raw D, as the paper (they were made before standardized D became the default)
EXP3_SHAPES = ("linear", "log_sigmoid", "neg_exp", "exp")
EXP_SUBSAMPLE = 20  # every 20th pair on all three tasks, as these grids were run (Walker2d's default is now every pair)
EXP_CRITIC_EPOCHS = 5  # the authors' 5 critic passes per iteration, as these grids were run (pinned: a default may change)
EXP_OBS_NORM = "frozen"  # observation statistics frozen after 10 iterations, as these grids were run (pinned)
EXP_NUM_ENVS = 1  # one rollout stream of 2048 steps, as these grids were run (pinned)


EXPERIMENTS: dict[str, dict] = {
    "exp1_reward_shapes": _experiment(
        "Experiment 1: the six reward shapes", "Fig. 2 (score vs trajectories), Fig. 3 (learning curves)",
        "exp1_reward_shapes",
        [dict(envs=TASKS, algos=("wdail",), shapes=PAPER_SHAPES, num_trajs=(1, 10), seeds=(0, 1), critic_loss=LOSS,
              reward_input=RAW, subsample=EXP_SUBSAMPLE, critic_epochs=EXP_CRITIC_EPOCHS,
              obs_norm=EXP_OBS_NORM, num_envs=EXP_NUM_ENVS)],
        "6 shapes x 3 tasks x 2 sizes x 2 seeds = 72 WDAIL runs of 1M steps (the paper: 4 sizes, 4 seeds)."),
    "exp2_algorithms": _experiment(
        "Experiment 2: WDAIL vs GAIL vs BC", "Fig. 4 (score vs trajectories), Fig. 5 (learning curves)",
        "exp2_algorithms",
        [dict(envs=TASKS, algos=("gail", "bc"), shapes=("exp",), num_trajs=(1, 5, 10, 50), seeds=(0, 1),
              subsample=EXP_SUBSAMPLE, critic_epochs=EXP_CRITIC_EPOCHS,
              obs_norm=EXP_OBS_NORM, num_envs=EXP_NUM_ENVS),
         dict(envs=TASKS, algos=("wdail",), shapes=("exp",), num_trajs=(5, 50), seeds=(0, 1), critic_loss=LOSS,
              reward_input=RAW, subsample=EXP_SUBSAMPLE, critic_epochs=EXP_CRITIC_EPOCHS,
              obs_norm=EXP_OBS_NORM, num_envs=EXP_NUM_ENVS)],
        "GAIL and BC x 4 sizes x 3 tasks x 2 seeds (48 runs, the 24 BC ones about a minute each) and WDAIL exp at "
        "5 and 50 trajectories (12 runs); WDAIL exp at 1 and 10 trajectories is borrowed from Experiment 1 (the "
        "same command and seed give the same run, so running it twice would only cost 12 x 1M steps). exp is "
        "the authors' default positive shape; should Experiment 1 find another positive shape clearly better, "
        "run it here at all four sizes and change 'borrows'. The random policy is 0 by the definition of the "
        "normalised score: no runs needed. GAIL's discriminator has the critic's size (100-100, as the paper says) "
        "and its gradient penalty (lambda 10, ImitationConfig.gp_lambda), as the GAIL code the authors' code grew "
        "from; without the penalty it saturates in the warm-up and Hopper stays at 0.00-0.04.",
        borrows={"exp1_reward_shapes": {"algo": "wdail", "reward_shape": "exp", "num_trajs": (1, 10),
                                        "critic_loss": LOSS, "reward_input": RAW}}),
    "exp3_survival_bias": _experiment(
        "Experiment 3: survival bias (beyond the paper)", "explains Fig. 2 (§3.3)",
        "exp3_survival_bias",
        [dict(envs=("Hopper-v5",), algos=("wdail",), shapes=EXP3_SHAPES[:3], num_trajs=(4,), seeds=(0, 1, 2),
              critic_loss=LOSS, reward_input=RAW, critic_epochs=EXP_CRITIC_EPOCHS,
              obs_norm=EXP_OBS_NORM, num_envs=EXP_NUM_ENVS),
         dict(envs=("Hopper-v5",), algos=("wdail",), shapes=EXP3_SHAPES, num_trajs=(4,), seeds=(0, 1, 2),
              fixed_horizon=True, critic_loss=LOSS, reward_input=RAW, critic_epochs=EXP_CRITIC_EPOCHS,
              obs_norm=EXP_OBS_NORM, num_envs=EXP_NUM_ENVS)],
        "Hopper only: 4 shapes x with/without a fixed horizon x 3 seeds = 24 runs, 4 trajectories (the authors' "
        "default); the 3 terminating exp runs are borrowed from wdail_exp_tanh (the same command), so 21 are run "
        "here. Three seeds, not two: the committed Hopper runs (wdail_exp) end anywhere from 0.02 to 0.98. "
        "--fixed-horizon trains with terminate_when_unhealthy=False; evaluation keeps termination.",
        borrows={"wdail_exp_tanh": {"env": "Hopper-v5", "algo": "wdail", "reward_shape": "exp", "num_trajs": 4,
                                    "fixed_horizon": False, "critic_loss": LOSS, "reward_input": RAW}}),
}


def experiment_dir(name: str, root: str = RESULTS_DIR) -> str:
    return os.path.join(root, EXPERIMENTS[name]["folder"])


def experiment_status(name: str, root: str = RESULTS_DIR) -> dict:
    """How far an experiment's own grids have got: {"expected", "finished", "stale", "running", "missing"}
    (counts of run folders; "stale": finished from a demo file no longer shipped, which the grid's
    command runs again; borrowed runs are counted by the experiment that owns them)."""
    out = experiment_dir(name, root)
    folders = [f for g in EXPERIMENTS[name]["grids"] for f, _ in
               grid(g["envs"], g["algos"], g["shapes"], g["num_trajs"], g["seeds"], 1, out,
                    fixed_horizon=g.get("fixed_horizon", False))]
    old = sum(stale(f) is not None for f in folders)
    done = sum(is_done(f) for f in folders) - old
    started = sum(os.path.isdir(f) and not is_done(f) for f in folders)
    return {"expected": len(folders), "finished": done, "stale": old, "running": started,
            "missing": len(folders) - done - old - started}


def experiment_complete(name: str, root: str = RESULTS_DIR, status: dict | None = None) -> bool:
    """Every run of the experiment's own grids finished from the shipped data, and so has every
    experiment it borrows runs from: Exp. 2's WDAIL cells at 1 and 10 trajectories are Exp. 1's runs,
    so Exp. 2 is not complete before Exp. 1 is. (A borrowed folder that is no experiment, such as
    Exp. 3's ``wdail_exp_tanh``, has no grid to count.) ``status``: {name: ``experiment_status``}
    already read, so that the run folders are not read again."""
    st = status[name] if status is not None else experiment_status(name, root)
    by_folder = {e["folder"]: n for n, e in EXPERIMENTS.items()}
    return st["finished"] == st["expected"] and all(
        experiment_complete(by_folder[b], root, status) for b in EXPERIMENTS[name]["borrows"] if b in by_folder)


def grids_main() -> int:
    """``python -m wdail_np grids``: the experiments' commands and how far each grid has got."""
    for name, e in EXPERIMENTS.items():
        st = experiment_status(name)
        print(f"# {e['title']} ({e['paper']}) -> wdail_np/results/{e['folder']}: {st['finished']} of "
              f"{st['expected']} runs finished, {st['stale']} to run again (made from a demo file no longer "
              f"shipped), {st['running']} started, {st['missing']} not started")
        print(f"# {e['note']}")
        for c in e["commands"]:
            print(c)
        print()
    return 0
