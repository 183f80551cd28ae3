"""collar-gym: data, simulation and a Gymnasium environment for robotic collar screwing.

Importing the package registers ``CollarScrew-v0`` (one attempt) and ``CollarScrewLine-v0``
(one pin: aborted attempts are followed by fresh ones) with Gymnasium. It needs no torch.
"""

from gymnasium.envs.registration import register, registry

from collar_gym.costs import DEFAULT_COSTS, DEFAULT_LINE_COSTS, LineCosts, TaskCosts
from collar_gym.data import CLASSES, Dataset, Episode, Outcome

__version__ = "0.1.0"

if "CollarScrew-v0" not in registry:
    register(
        id="CollarScrew-v0",
        entry_point="collar_gym.envs.collar_screw:CollarScrewEnv",
        vector_entry_point="collar_gym.envs.vector:CollarScrewVectorEnv",
    )

if "CollarScrewLine-v0" not in registry:
    register(
        id="CollarScrewLine-v0", entry_point="collar_gym.envs.collar_screw_line:CollarScrewLineEnv"
    )

__all__ = [
    "CLASSES", "DEFAULT_COSTS", "DEFAULT_LINE_COSTS", "Dataset", "Episode", "LineCosts", "Outcome",
    "TaskCosts", "__version__",
]  # fmt: skip
