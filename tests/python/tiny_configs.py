"""Small run configs shared by the tests (settings for ``pcrl.config.make_config``)."""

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

#: A tiny MO-Hopper-2obj TD3 config: 300 steps in rounds of 100, 50 random steps, batch 32 in 4 preference
#: groups, a 2 x 16 network, an evaluation on the 0.5 grid with 1 episode per preference.
TINY_TD3 = dict(
    env="mo-hopper-2obj",
    seed=0,
    total_steps=300,
    steps_per_round=100,
    start_steps=50,
    batch_size=32,
    hidden_units=16,
    hidden_layers=2,
    max_episode_steps=50,
    eval_resolution=0.5,
    eval_episodes=1,
    eval_envs=8,
    progress=False,
    checkpoint_every=1,
    value_states=2,
    preference_groups=4,
)
