"""PCRL training algorithms: PPO with a policy-level MOO update (``pcrl.algos.ppo``).

``networks`` holds the preference-conditioned actor and critic, ``buffers`` the rollout
storage and the multi-objective returns, ``baselines`` the honest names of the two
re-implemented baselines (capql-style, pdmorl-style).
"""
