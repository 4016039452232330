"""Baselines trained and evaluated in this simulator (VPG, Zeng et al. 2018).

Their commands (train-vpg, table, latency) are in pushgrasp.cli.baselines.
"""
