"""The policies, one module per family; all share :class:`agents.common.VerdictPolicy`."""

from agents.policies.baselines import AlwaysMountedPolicy, FullLengthPolicy
from agents.policies.cost_aware import CostAwarePolicy, WaitingCost
from agents.policies.oracle import OraclePolicy
from agents.policies.threshold import ThresholdPolicy

__all__ = [
    "AlwaysMountedPolicy", "CostAwarePolicy", "FullLengthPolicy", "OraclePolicy",
    "ThresholdPolicy", "WaitingCost",
]  # fmt: skip
