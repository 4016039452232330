"""Policies: ``act(obs, info) -> action`` over the ClutterEnv action Dict."""

from pushgrasp.agents.base import Policy, make_action
from pushgrasp.agents.oracle import OraclePolicy
from pushgrasp.agents.random_policy import RandomPolicy

__all__ = ["OraclePolicy", "Policy", "RandomPolicy", "make_action", "make_policy"]


def make_policy(name: str, **kwargs) -> Policy:
    """Build a policy by name; learned policies are registered by the agents that define them."""
    from pushgrasp.agents.registry import build

    return build(name, **kwargs)
