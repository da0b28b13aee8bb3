"""A PCRL-PPO trainer that dies at a chosen round: the stand-in for a killed process in the run tests."""

from __future__ import annotations

from pcrl.algos import ppo


class Crash(RuntimeError):
    """The stand-in for a process dying in a round."""


def crashing_trainer(crash_at: int):
    """A trainer factory for ``pcrl.train(..., trainer=...)``: PCRL-PPO's trainer that raises Crash when
    round ``crash_at`` starts."""

    def build(config):
        trainer = ppo.Trainer(config)
        run_round = trainer.run_round

        def run_or_crash(r):
            if r == crash_at:
                raise Crash(f"crash in round {r}")
            return run_round(r)

        trainer.run_round = run_or_crash
        return trainer

    return build
