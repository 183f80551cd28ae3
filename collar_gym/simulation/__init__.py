"""The MuJoCo simulation of collar screwing: the embedded default data source.

>>> from collar_gym.simulation import Conditions, Simulator
>>> episode = Simulator().run(Conditions(offset=(0.003, 0.0)), "demo")
>>> episode.outcome.value
'mounted'
"""

import os

if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    os.environ["MUJOCO_GL"] = "egl"  # headless: MuJoCo reads this when it is first imported

from collar_gym.simulation.dataset import (  # noqa: E402
    DEFAULT_EPISODES,
    DEFAULT_SEED,
    cached_dataset,
    class_frequencies,
    default_dataset,
    episode_conditions,
    simulate_dataset,
)
from collar_gym.simulation.params import DAMAGE_KINDS, Conditions, SimParams  # noqa: E402
from collar_gym.simulation.render import RenderUnavailable, render_frame  # noqa: E402
from collar_gym.simulation.simulator import (  # noqa: E402
    MODEL_PATH,
    SIM_VERSION,
    LiveEpisode,
    Simulator,
    load_model,
)

__all__ = [
    "DAMAGE_KINDS", "DEFAULT_EPISODES", "DEFAULT_SEED", "MODEL_PATH", "SIM_VERSION",
    "Conditions", "LiveEpisode", "RenderUnavailable", "SimParams", "Simulator",
    "cached_dataset", "class_frequencies", "default_dataset", "episode_conditions",
    "load_model", "render_frame", "simulate_dataset",
]  # fmt: skip
