"""Small run configs shared by the PPO tests (settings for ``pcrl.config.make_config``)."""

from __future__ import annotations

#: A tiny Fruit-Tree PPO config: 3 objectives, 2 envs x 2 rounds x 2 episodes per preference, one minibatch
#: per update, one epoch, a 2 x 16 network.
TINY_TREE = dict(
    reward_dim=3,
    num_preference_samples=4,
    episodes_per_preference=2,
    num_envs=2,
    timesteps_per_update=6,
    minibatch_size=1000,
    update_epochs=1,
    hidden_units=16,
    hidden_layers=2,
    progress=False,
)
