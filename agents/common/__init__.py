"""What every agent shares: the policy interface, stream reconstruction and beliefs."""

from agents.common.belief import Belief, Scorer
from agents.common.policies import VerdictPolicy
from agents.common.stream import StreamSpec, StreamState

__all__ = ["Belief", "Scorer", "StreamSpec", "StreamState", "VerdictPolicy"]
