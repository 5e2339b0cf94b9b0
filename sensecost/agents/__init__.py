"""Agents: their config model, the numba kernels, their pure-Python twin, one-run driver."""

from sensecost.agents.params import KernelParams, epsilon_schedule
from sensecost.agents.run import Episodes, RunResult, train_agent
from sensecost.agents.spec import AgentSpec, EpsilonSpec, make_params

__all__ = [
    "AgentSpec",
    "Episodes",
    "EpsilonSpec",
    "KernelParams",
    "RunResult",
    "epsilon_schedule",
    "make_params",
    "train_agent",
]
