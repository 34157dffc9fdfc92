"""Reading the records of runs made by earlier versions: ``config.json`` (or a checkpoint's copy of
it) -> today's ``ImitationConfig``. Settings added since a run was recorded take the value that run
used (``LEGACY``), settings removed since must hold the one value this version runs with
(``REMOVED``), and the observation statistics of a record made before ``obs_norm`` are named from
the fields that said them (``OBS_NORM_FIELDS``).
"""
from __future__ import annotations

import dataclasses

from ..imitation.config import ImitationConfig, OBS_NORMS

LEGACY = {"reward_input": "raw", "leave_out_weak": 0.0, "num_envs": 1}
"""Settings added after runs were recorded -> the value those runs used (not today's default). A
record without ``num_envs`` ran one rollout stream per worker process (``legacy_streams``)."""
REMOVED = {"ppo": {"pi_out_gain": 1.0}}
"""Settings that runs recorded and this version no longer has -> the one value it runs with."""
OBS_NORM_FIELDS = {(None, False, False): "running", (10, False, False): "frozen",
                   (10, True, False): "frozen_expert", (10, False, True): "frozen_critic_expert"}
"""A record made before ``obs_norm`` existed said it in three fields: (``ppo.freeze_obs_norm_after``,
``obs_norm_expert``, ``critic_norm_expert``; the last two False where absent) -> the name."""


def recorded_obs_norm(record: dict) -> str:
    """The ``--obs-norm`` of a run record: its ``obs_norm``, or for a record made before that field,
    the name its three fields stand for (``OBS_NORM_FIELDS``); a setting no name stands for is
    described as such ("frozen after 200 iterations")."""
    if "obs_norm" in record:
        return record["obs_norm"]
    ppo = record.get("ppo")  # a record without it had the imitation runs' PPO, whose statistics froze
    after = ppo.get("freeze_obs_norm_after") if isinstance(ppo, dict) else 10
    expert, critic = bool(record.get("obs_norm_expert", False)), bool(record.get("critic_norm_expert", False))
    return OBS_NORM_FIELDS.get((after, expert, critic), f"frozen after {after} iterations"
                               + (" with the expert's states" if expert else "")
                               + (" with the expert's states in the critic's" if critic else ""))


def config_from_record(record: dict) -> ImitationConfig:
    """The config of a saved run (``config.json`` or a checkpoint's copy of it). Settings added
    since a run was saved take the value that reproduces that run (``LEGACY``), not today's
    default: a run recorded before ``reward_input`` existed read the raw D. Settings removed since
    (``REMOVED``) must hold the value this version runs with; another is refused (ValueError), as
    this version cannot make that run, as is a record of observation statistics no ``--obs-norm``
    stands for (``recorded_obs_norm``). Fields nobody knows are left out."""
    def kept(rec: dict, removed: dict, where: str) -> dict:
        for k, v in removed.items():
            if not isinstance(v, dict) and k in rec and rec[k] != v:
                raise ValueError(f"the run has {where}{k} = {rec[k]!r}; this version runs only with {v!r}")
        return {k: v for k, v in rec.items() if k not in removed or isinstance(removed[k], dict)}

    names = {f.name for f in dataclasses.fields(ImitationConfig)}
    rec = kept({k: v for k, v in record.items() if k in names or k in REMOVED}, REMOVED, "")
    rec["obs_norm"] = recorded_obs_norm(record)
    if rec["obs_norm"] not in OBS_NORMS:
        raise ValueError(f"the run's observation statistics were {rec['obs_norm']}: no --obs-norm of this version")
    if isinstance(rec.get("ppo"), dict):
        rec["ppo"] = {k: v for k, v in kept(rec["ppo"], REMOVED["ppo"], "ppo.").items() if k != "freeze_obs_norm_after"}
    if "num_envs" not in record:
        rec["num_envs"] = legacy_streams(record)
    return ImitationConfig(**{**LEGACY, **rec})


def legacy_streams(record: dict) -> int:
    """The rollout streams of a record made before ``num_envs``: one per worker process."""
    w = record.get("workers", 1)
    return w if isinstance(w, int) and not isinstance(w, bool) and w >= 1 else 1
