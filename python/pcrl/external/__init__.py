"""Adapters that train other projects' MORL algorithms and score them with pcrl's evaluation.

``pcrl.external.morl_baselines`` trains morl-baselines' GPI-LS, GPI-PD, Envelope and PCN on
Fruit-Tree and writes Table 2 of the paper beside pcrl's PreCo (``pcrl reproduce table2``). The
algorithms themselves come from the optional extra ``pcrl[external]``; only the parts that run
them import it.
"""
