"""``anneal_critic_lr``: the critic's learning rate decays linearly to 0 over the run, read from
the iteration count; off by default (the critic keeps ``critic_lr``)."""
import pytest

from wdail_np.imitation.config import ImitationConfig
from wdail_np.imitation.wdail import train
from wdail_np.rl.training import Hooks

SMALL = dict(env_id="InvertedPendulum-v5", steps=4 * 256, warmup_iters=1, warmup_epochs=1, critic_epochs=1,
             eval_every=10**6, eval_episodes=1, ppo=dict(rollout_steps=256, minibatch_size=64, epochs=1, norm_reward=True))


@pytest.mark.parametrize("anneal", [False, True])
def test_critic_lr_follows_the_schedule(anneal):
    seen = []
    train(ImitationConfig(anneal_critic_lr=anneal, critic_lr=2e-3, **SMALL),
          hooks=Hooks(iteration=lambda run, row: seen.append(run.adversary.adam.lr)))
    want = [2e-3 * (1 - k / 4) for k in range(4)] if anneal else [2e-3] * 4
    assert seen == pytest.approx(want)
    assert ImitationConfig().anneal_critic_lr is False
