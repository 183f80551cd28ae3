"""collar-gym: data, simulation and a Gymnasium environment for robotic collar screwing.

Importing the package registers ``CollarScrew-v0`` with Gymnasium. It needs no torch.
"""

from gymnasium.envs.registration import register, registry

from collar_gym.costs import DEFAULT_COSTS, TaskCosts
from collar_gym.data import CLASSES, Dataset, Episode, Outcome

__version__ = "0.1.0"

if "CollarScrew-v0" not in registry:
    register(
        id="CollarScrew-v0",
        entry_point="collar_gym.envs.collar_screw:CollarScrewEnv",
        vector_entry_point="collar_gym.envs.vector:CollarScrewVectorEnv",
    )

__all__ = ["CLASSES", "DEFAULT_COSTS", "Dataset", "Episode", "Outcome", "TaskCosts", "__version__"]
