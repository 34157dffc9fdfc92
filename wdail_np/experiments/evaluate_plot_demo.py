"""The ``evaluate``, ``plot`` and ``demo`` commands: a saved policy's return, the learning curves of
run folders, and the README's main job (a WDAIL run with its curve and a GIF)."""
from __future__ import annotations

import os
import sys

from ..imitation.demos import DemoError, load_demos, shipped_demos_path
from ..rl.envs import make_env
from ..io.limits import check_int, check_seed, MAX_EPISODES
from ..rl.evaluation import EVAL_SEED_OFFSET, evaluate_policy, normalized_score
from ..rl.policy import check_policy_dims, load_policy, policy_from_arrays
from ..io.files import distinct_paths, read_npz
from .plotting import plot_runs
from .results import curve, load_run
from .train import train_main
from .validate import check_path, FIGURE_SUFFIXES

# The README's main job: WDAIL, shape exp, 4 shipped Hopper-v5 trajectories (every 20th pair).
DEMO_ENV = "Hopper-v5"
DEMO_STEPS = 600_000
DEMO_WORKERS = 2
"""The demo's rollout worker processes, one per rollout stream of ``train``'s default: execution
only (any number gives the same run); on two cores the rollout is faster, on one the two
processes share it."""
NOTEBOOKS_EXTRA = "pip install 'wdail_np[notebooks]'"
OPTIONAL_MODULES = {"matplotlib": "matplotlib (figures)", "PIL": "Pillow (GIFs)", "nbformat": "nbformat (notebooks)",
                    "nbclient": "nbclient (notebooks)", "jupyter_client": "jupyter (notebooks)",
                    "ipykernel": "ipykernel (notebooks)"}
"""Modules of the ``notebooks`` extra (pyproject.toml) that a command may need: without them the
main job still runs; a figure or a GIF ends with one line naming the extra."""


def missing_part(e: ImportError) -> str | None:
    """One line for a module that is not installed (``e.name``): what to install; None for others."""
    top = (e.name or "").split(".")[0]
    if top in OPTIONAL_MODULES:
        return f"{OPTIONAL_MODULES[top]} is not installed: {NOTEBOOKS_EXTRA}"
    if top in ("gymnasium", "mujoco", "numpy", "threadpoolctl"):
        return (f"{top}, a dependency of wdail_np, is not installed: pip install wdail_np (from a clone: "
                "pip install -r requirements.txt)")
    return None


def load_evaluated_policy(path: str):
    """(policy, its metadata, True if it is the expert of a demo file): ``evaluate --policy`` takes a
    ``policy.npz`` or a demo file, whose expert policy it holds (``expert/...``, the shipped files'
    too); either is checked whole before any episode."""
    arrays = read_npz(path, "policy file")
    if "expert/meta" in arrays:
        pol, meta = policy_from_arrays(arrays, "expert/", what=f"the expert policy in demo file {path!r}")
        return pol, meta, True
    pol, meta = policy_from_arrays(arrays, what=f"policy file {path!r}")
    return pol, meta, False


def evaluate_main(policy_path: str, episodes: int = 10, seed: int = 10_000, gif: str | None = None,
                  env_id: str | None = None, log=lambda line: print(line, file=sys.stderr)) -> dict:
    """Deterministic return of a saved policy (and its normalised score when demos ship). The
    flags are checked (``validate``) and the policy file whole (``load_evaluated_policy``) before
    any episode. A demo file is scored through the expert policy it holds, and says so (``log``,
    stderr: stdout is the JSON)."""
    check_int("--episodes", episodes, 1, MAX_EPISODES)
    check_seed("--seed", seed)
    if gif:
        import PIL  # noqa: F401  (Pillow writes the GIF: missing, the command stops here, before any episode)
    pol, meta, expert = load_evaluated_policy(policy_path)
    if expert:
        log(f"note: {policy_path} is a demo file: evaluating the expert policy it holds (expert/...)")
    env_id = env_id or meta.get("env_id")
    if not env_id:
        raise ValueError(f"policy {policy_path!r} does not record its env; pass --env")
    env = make_env(env_id)
    try:
        check_policy_dims(pol, meta, env, policy_path)  # a clear message, before any episode runs
    finally:
        env.close()
    ev = evaluate_policy(env_id, pol, episodes, seed=seed)
    out = {"policy": policy_path, **({"policy_from": "the expert of a demo file"} if expert else {}),
           "env": env_id, "episodes": episodes, "seed": seed,
           "mean_return": ev["mean_return"], "std_return": ev["std_return"], "mean_length": ev["mean_length"],
           "normalized_score": None}
    try:
        d = load_demos(shipped_demos_path(env_id), num_trajs=1)
        out["normalized_score"] = normalized_score(ev["mean_return"], d.random_return, d.expert_return)
    except (FileNotFoundError, DemoError):
        pass
    if gif:
        from .render import render_failure, RenderError, rollout_frames, save_gif
        try:
            frames, _ = rollout_frames(env_id, pol, steps=300, seed=seed)
        except RenderError as e:
            raise RuntimeError(f"--gif {gif!r}: no GIF: {render_failure(e)}") from None
        save_gif(frames, gif)
        out["gif"] = gif
    return out


def plot_main(run_dirs: list[str], out: str, log=lambda line: print(line, file=sys.stderr)) -> dict:
    """The learning curves of ``run_dirs`` into the figure ``out``; a folder without an evaluated
    normalised score yet is refused (its curve would be missing without a word), and a folder
    named twice (``RUN RUN/``, a link to it) is drawn once, said through ``log``."""
    check_path("--out", out, "the figure to write", suffixes=FIGURE_SUFFIXES)
    run_dirs, repeated = distinct_paths(run_dirs)
    for again, first in repeated:
        log(f"note: {again!r} is the run folder {first!r} again: counted once")
    for d in run_dirs:
        if not curve(load_run(d).rows)[0].size:
            raise ValueError(f"plot: {os.path.join(d, 'progress.csv')!r} holds no evaluated normalised score yet "
                             "(no evaluation has finished): plot the run after its first evaluation")
    groups = plot_runs(run_dirs, out)
    return {"figure": out, "configurations": groups}


def demo_main(out: str = "runs/demo", steps: int = DEMO_STEPS, seed: int = 0, overwrite: bool = False, log=print,
              gif_steps: int = 300, workers: int = DEMO_WORKERS) -> dict:
    """``train``'s default run (WDAIL, exp, 4 shipped Hopper-v5 trajectories: ``ImitationConfig``)
    with only ``steps``, ``seed`` and ``out`` its own; then a learning-curve PNG and a GIF. An
    earlier demo in ``out`` is replaced; any other run there is refused unless ``overwrite``
    (``runfolder.new_run``), as ``train`` refuses it. ``workers``: rollout worker processes
    (``ImitationConfig.workers``; execution only, ``DEMO_WORKERS`` by default)."""
    summary = train_main("wdail", DEMO_ENV, out, steps=steps, seed=seed, overwrite=overwrite, log=log, command="demo",
                         workers=workers)
    png = os.path.join(out, "learning_curve.png")
    try:
        plot_main([out], png)
    except ImportError as e:  # matplotlib is optional: the run and its numbers stand
        if missing_part(e) is None:
            raise
        log(f"(no learning curve: {missing_part(e)})")
        png = None
    gif = os.path.join(out, "policy.gif")
    try:
        from .render import render_failure, rollout_frames, save_gif
        pol, _ = load_policy(os.path.join(out, "policy.npz"))
        frames, _ = rollout_frames(DEMO_ENV, pol, steps=gif_steps, seed=seed + EVAL_SEED_OFFSET)
        save_gif(frames, gif)
    except ImportError as e:
        log(f"(no GIF: {missing_part(e) or f'rendering failed with {type(e).__name__}: {e}'})")
        gif = None
    except Exception as e:  # no renderer on this machine: the numbers and the plot still stand
        log(f"(no GIF: {render_failure(e)})")
        gif = None
    log(f"normalised score {summary['final_normalized_score']:.3f} (expert 1, random 0) after "
        f"{summary['env_steps']} env steps in {summary['wall_seconds'] / 60:.1f} min"
        + ("; " if png or gif else "")
        + ", ".join([f"curve {png}"] * bool(png) + [f"GIF {gif}"] * bool(gif)))
    return summary
