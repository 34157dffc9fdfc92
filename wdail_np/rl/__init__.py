"""Reinforcement learning on gymnasium tasks: environments, normalisers, the Gaussian policy,
rollouts and GAE, PPO (Eq. 10) and its training loop, evaluation, rendering, run files."""
