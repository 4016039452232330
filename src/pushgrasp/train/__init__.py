"""Training stages: oracle data collection, supervised pretraining, TD3 grasp and push RL, and
the pipeline that runs them from scratch (pipeline).

Modules here import from agents/env/models but nothing below imports them (the layers of
tests/test_layers.py).
"""
