"""Agents behind one protocol (``base``): SB3 off-policy (``sb3``), rsl-rl PPO (``rslrl``), baselines."""

from getup_bench.agents.base import AGENTS, Agent, AgentError, Policy, get_agent

__all__ = ["AGENTS", "Agent", "AgentError", "Policy", "get_agent"]
