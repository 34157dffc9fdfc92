"""What a run takes in place of the package's functions (``overrides``: name -> function, e.g. a
student's homework through ``train --homework DIR``) and which of them a run of each algorithm
calls: what ``config.json`` and ``summary.json`` list under "homework"."""
from __future__ import annotations

from ..imitation.bc import OVERRIDABLE as BC_FUNCTIONS
from ..imitation.critic import OVERRIDABLE as CRITIC_FUNCTIONS
from ..rl.ppo import OVERRIDABLE as PPO_FUNCTIONS

HOMEWORK_FUNCTIONS = PPO_FUNCTIONS + CRITIC_FUNCTIONS + BC_FUNCTIONS
"""The functions a run can be given in place of the package's (``overrides``: name -> function, e.g.
a student's homework through ``train --homework DIR``); passed down explicitly to PPO, the critic
and BC, which look them up by name."""


def homework_used(overrides: dict | None, algo: str, critic_loss: str = "wd", gp_lambda: float = 10.0) -> list[str]:
    """The names of ``overrides`` that a run of ``algo`` calls, sorted: what config.json and
    summary.json list under "homework". The double backprop (``input_gradient``,
    ``input_gradient_backward``, ``gradient_penalty``) is used only when there is a penalty, and
    not at all next to a replaced ``wgan_gp_loss``, which brings its own; a replaced
    ``wgan_gp_loss`` implements Eq. 11 as written, so it refuses ``critic_loss='tanh_wd'``."""
    overrides = overrides or {}
    unknown = sorted(set(overrides) - set(HOMEWORK_FUNCTIONS))
    if unknown:
        raise ValueError(f"no run can take {', '.join(unknown)} in place of the package's; "
                         f"known: {', '.join(HOMEWORK_FUNCTIONS)}")
    if algo == "bc":
        return sorted(set(BC_FUNCTIONS) & set(overrides))
    used = set(PPO_FUNCTIONS)
    if algo == "wdail" and "wgan_gp_loss" in overrides:
        if critic_loss != "wd":
            raise ValueError(f"the homework's wgan_gp_loss implements the paper's Eq. 11 (critic loss 'wd'), not "
                             f"{critic_loss!r}: drop --critic-loss {critic_loss} or the workspace's wgan_gp_loss")
        used.add("wgan_gp_loss")
    elif gp_lambda > 0:
        used |= set(CRITIC_FUNCTIONS) - {"wgan_gp_loss"}
    return sorted(used & set(overrides))


def log_homework(homework: list[str], log) -> None:
    if homework:
        log(f"homework: {', '.join(homework)} from the workspace, in place of the package's")
