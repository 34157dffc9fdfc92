"""PPO on the environment's own reward (how the experts are trained): a plain loop of
``EnvRewardPPO.iteration``, wrapped by ``training.Checkpoints`` and resumable exactly through its
checkpoint, the simulator state included.

Order (Spinning Up): seed → env → networks and optimiser (``PPO``) → one rollout stream → loop.
Every ``eval_every`` env steps (and at the end) the deterministic policy is evaluated on a
separately seeded env (``EVAL_SEED_OFFSET``); the best evaluated policy is kept.
"""
from __future__ import annotations

import json
import os

import numpy as np

from .envs import env_dims, make_env
from .evaluation import EVAL_SEED_OFFSET, evaluate_policy
from ..io.files import fmt_line, rng_state, set_rng_state
from ..io.limits import check_int, MAX_ENV_STEPS
from .ppo import PPO
from .config import PPOConfig
from .rollout import Streams
from .training import Checkpoints, restore, rounded_steps_note
from ..io.checkpoint import load_checkpoint


class EnvRewardPPO:
    """State of a PPO run on the env's reward and its ``iteration`` (collect T steps, K epochs)."""

    def __init__(self, env_id: str, steps: int, seed: int, cfg: PPOConfig, eval_every: int = 50_000,
                 eval_episodes: int = 5, overrides: dict | None = None):
        check_int("--steps", steps, 1, MAX_ENV_STEPS)
        self.env_id, self.seed, self.cfg = env_id, seed, cfg
        self.eval_every, self.eval_episodes = eval_every, eval_episodes
        self.rng = np.random.default_rng(seed)
        self.env = make_env(env_id, seed=seed)
        od, ad = env_dims(self.env)
        self.iterations = max(steps // cfg.rollout_steps, 1)
        self.agent = PPO(od, ad, cfg, self.rng, self.iterations, overrides=overrides)  # e.g. a student's gae
        self.runner = Streams(env_id, 1, seed, cfg.rollout_steps)  # one stream, its own action noise
        self.next_eval = eval_every
        self.best, self.best_return = None, -np.inf
        self.recent: list[float] = []  # the last 10 training episodes' returns

    @property
    def iterations_done(self) -> int:
        return self.agent.iteration

    @property
    def env_steps(self) -> int:
        return self.agent.iteration * self.cfg.rollout_steps

    def iteration(self) -> dict:
        """Collect T steps with the current policy, then PPO on the env's reward."""
        ro = self.agent.collect(self.runner)
        m = self.agent.update(ro, ro.env_rewards, self.rng)
        self.recent = (self.recent + ro.episode_returns)[-10:]
        row = {"iteration": self.agent.iteration, "env_steps": self.env_steps, "wall_seconds": float("nan"),
               "train_return": float(np.mean(self.recent)) if self.recent else float("nan"),
               "eval_return": float("nan")}
        if self.env_steps >= self.next_eval or self.agent.iteration == self.iterations:
            self.next_eval += self.eval_every
            ev = evaluate_policy(self.env_id, self.agent.policy, self.eval_episodes, seed=self.seed + EVAL_SEED_OFFSET)
            row["eval_return"] = ev["mean_return"]
            if ev["mean_return"] >= self.best_return:
                self.best_return, self.best = ev["mean_return"], self.agent.policy.state_dict()
        row.update(m)
        return row

    @staticmethod
    def progress_line(row: dict) -> str:
        return fmt_line({"it": row["iteration"], "steps": row["env_steps"], "return": row["train_return"],
                         "eval": row["eval_return"], "kl": row["approx_kl"], "clip": row["clip_frac"],
                         "ev": row["explained_variance"], "steps/s": round(row["steps_per_second"])})

    def state_dict(self) -> dict[str, np.ndarray]:
        out = self.agent.state_dict()
        out.update(self.runner.state_dict())
        out.update({"rng": rng_state(self.rng), "trainer/next_eval": np.array(self.next_eval),
                    "trainer/recent": np.array(self.recent, dtype=np.float64)})
        if self.best is not None:  # before the first evaluation there is no best policy (and its return is -inf)
            out["trainer/best_return"] = np.array(self.best_return)
            out.update({f"best/{k}": v for k, v in self.best.items()})
        return out

    def load_state_dict(self, state: dict) -> None:
        self.agent.load_state_dict(state)
        self.runner.load_state_dict(state)
        set_rng_state(self.rng, state["rng"])
        self.next_eval = int(state["trainer/next_eval"])
        self.best_return = float(state["trainer/best_return"]) if "trainer/best_return" in state else -np.inf
        self.recent = [float(v) for v in state["trainer/recent"]]
        self.best = {k[len("best/"):]: np.array(v) for k, v in state.items() if k.startswith("best/")} or None


def _differences(config: dict, saved: dict) -> str:
    """'--steps 2048 (the checkpoint has 4096); ...' for the settings two configs disagree on."""
    flags = {"env_id": "--env", "steps": "--steps", "seed": "--seed"}
    out = [f"{flags.get(k, k)} {config.get(k)} (the checkpoint has {saved.get(k)})"
           for k in sorted(set(config) | set(saved)) if k != "ppo" and config.get(k) != saved.get(k)]
    ppo, sppo = config.get("ppo") or {}, saved.get("ppo") if isinstance(saved.get("ppo"), dict) else {}
    out += [f"ppo.{k} {ppo.get(k)} (the checkpoint has {sppo.get(k)})" for k in sorted(set(ppo) | set(sppo))
            if json.loads(json.dumps(ppo.get(k))) != sppo.get(k)]
    return "; ".join(out[:4]) or "other settings"


def train_ppo(env_id: str, steps: int, seed: int, cfg: PPOConfig, ckpt_path: str | None = None,
              eval_every: int = 50_000, eval_episodes: int = 5, checkpoint_every: int = 20, log=print,
              resume_command: str = "", overrides: dict | None = None):
    """PPO on the environment's reward. Returns (agent, best_arrays, rows, info).

    ``overrides`` (name -> function, ``ppo.OVERRIDABLE``) replaces PPO's own functions, e.g. by a
    student's (chapter 04).

    With ``ckpt_path`` the run is checkpointed there every ``checkpoint_every`` iterations and at
    the end; if the file exists the run continues from it, exactly where it stopped."""
    trainer = EnvRewardPPO(env_id, steps, seed, cfg, eval_every, eval_episodes, overrides)
    config = {"env_id": env_id, "steps": steps, "seed": seed, "ppo": cfg.to_dict(), "eval_every": eval_every,
              "eval_episodes": eval_episodes}
    rows, wall0 = [], 0.0
    if ckpt_path and os.path.exists(ckpt_path):
        state, meta, rows = load_checkpoint(ckpt_path)
        if json.loads(json.dumps(config)) != meta.get("config"):
            raise ValueError(f"checkpoint {ckpt_path!r} belongs to another run ({_differences(config, meta['config'])}): "
                             "run the command that made it to continue it, or delete it to start again")
        restore(trainer, (state, meta, rows), ckpt_path)
        wall0 = float(meta["wall_seconds"])
        log(f"resuming {env_id} from iteration {trainer.iterations_done}/{trainer.iterations} ({ckpt_path})")
    elif rounded_steps_note(steps, cfg.rollout_steps, trainer.iterations):
        log(rounded_steps_note(steps, cfg.rollout_steps, trainer.iterations))
    hooks = Checkpoints(ckpt_path, config, trainer.iterations, checkpoint_every, resume_command, rows, wall0,
                        line=trainer.progress_line, log=log)

    def loop():
        hooks.started(trainer)
        with np.errstate(all="ignore"):  # a non-finite number is reported by the checkpoint, in one line
            while trainer.iterations_done < trainer.iterations:
                hooks.iteration(trainer, trainer.iteration())

    try:
        hooks.wrap(loop)
    finally:
        trainer.runner.close()
        trainer.env.close()
    return trainer.agent, trainer.best, rows, {"best_eval_return": trainer.best_return,
                                               "iterations": trainer.iterations,
                                               "wall_seconds": rows[-1]["wall_seconds"] if rows else 0.0}
