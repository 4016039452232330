"""Evaluation: the metrics (metrics), running policies over seeds (evaluate), Table 1 (table),
the τ sweep and decision pictures (explain), the simulator benchmark (benchmark) and the
figures (viz).

Its modules sit at different layers (tests/test_layers.py): metrics at the bottom, viz beside
the agents, evaluate above the executors, table and explain at the top; so this package
imports none of them itself.
"""
