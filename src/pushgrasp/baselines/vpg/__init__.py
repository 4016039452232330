"""The VPG baseline (Zeng et al. 2018): its greedy policy (policy) over the Q networks of
pushgrasp.models.vpg, and its training (train)."""
