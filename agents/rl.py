"""RL early stopping with Stable-Baselines3: learn when to commit, from the environment's costs.

The agent plays ``CollarScrew-v0`` (reward = minus the task cost) on vectorised copies of
the environment. Two observations, chosen by ``RLConfig.observation``:

- ``"window"``: the environment's own observation, the last ``window`` normalised samples
  and the elapsed time (SB3's ``MultiInputPolicy``); the agent learns features and timing
  at once, from few episodes.
- ``"belief"`` (default): :class:`BeliefObservation`, a ``gymnasium.ObservationWrapper``
  that replaces it by the classifier's calibrated class probabilities plus the elapsed
  time in minutes, ``Box(0, inf, (4,))`` (``MlpPolicy``); the classifier does the seeing,
  the agent learns when its belief is worth acting on. With ``actions="halt"`` (the
  default for it) :class:`HaltingActions` reduces the actions to ``Discrete(2)``: wait, or
  commit the verdict of least expected cost under the belief, as EARLIEST's halting
  policy leaves the class to the classifier; ``actions="verdict"`` keeps the four.

Train the belief agent on validation episodes (not the classifier's training episodes:
there its belief is over-confident). ``wait_bias`` raises PPO's initial "wait" logit so
that early episodes reach the informative end of the recording; it is 0 by default: on the
default data, 40k steps with a bias of 2 or 4 learned to wait to the end, with none to
commit as soon as the belief rests on evidence (both measured, neither good: see the
report). DQN explores with epsilon-greedy.

Every hyperparameter is in :class:`~agents.common.rl_config.RLConfig`, saved resolved as
``rl.json`` next to the SB3 model (``model.zip``); :func:`load` reads both back. Beside
them ``episodes.json`` records the dataset folder and the ids of the episodes the agent
learned on, so a run can be traced to its data. Training is deterministic for a seed (same
machine, same threads).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecEnv

from agents.common.belief import Belief, Scorer, bayes_verdict
from agents.common.env_access import env_attribute, episode_ids
from agents.common.policies import WAIT, VerdictPolicy, verdict_action
from agents.common.rl_config import RLConfig, learn, load, run_folder
from agents.common.stream import StreamSpec, StreamState
from agents.common.wrappers import ReplaySubset
from collar_gym.costs import DEFAULT_COSTS, TaskCosts
from collar_gym.data import Dataset

if TYPE_CHECKING:
    from classifiers.artifacts import Artifact

__all__ = [
    "ELAPSED_SCALE",
    "BeliefObservation",
    "HaltingActions",
    "RLConfig",
    "RLPolicy",
    "belief_features",
    "halt_action",
    "load",
    "make_env",
    "train",
]

#: Elapsed time is given to the belief agent in minutes (recordings last about one).
ELAPSED_SCALE = 60.0


def belief_features(proba: np.ndarray, elapsed: float) -> np.ndarray:
    """The belief agent's observation: 3 class probabilities and the elapsed minutes."""
    return np.concatenate([proba, [elapsed / ELAPSED_SCALE]]).astype(np.float32)


class BeliefObservation(gym.ObservationWrapper, gym.utils.RecordConstructorArgs):
    """Replace ``CollarScrew-v0``'s observation by the classifier's belief and the elapsed time.

    :param env: a ``CollarScrew-v0`` environment (possibly wrapped).
    :param belief: the classifier's calibrated belief (its cache is shared by every copy).
    """

    def __init__(self, env: gym.Env, belief: Belief) -> None:
        gym.utils.RecordConstructorArgs.__init__(self, belief=belief)  # env.spec
        gym.ObservationWrapper.__init__(self, env)
        self.belief = belief
        self.stream_spec = StreamSpec.from_env(env)
        belief.check_channels(self.stream_spec.channels)
        self.observation_space = spaces.Box(0.0, np.inf, (4,), np.float32)
        self._state = StreamState()
        self.proba, self.ready = np.full(3, 1.0 / 3), False

    def reset(self, **kwargs):
        self._state = StreamState()
        return super().reset(**kwargs)

    def observation(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        elapsed = float(observation["elapsed"][0])
        self._state.update(self.stream_spec, observation["signals"], elapsed)
        self.proba = self.belief(self._state)
        self.ready = self.belief.ready(self._state)
        return belief_features(self.proba, elapsed)


class HaltingActions(gym.ActionWrapper, gym.utils.RecordConstructorArgs):
    """``Discrete(2)`` over a :class:`BeliefObservation`: 0 waits, 1 commits the belief's verdict.

    The verdict is the class of least expected cost under the current calibrated belief.

    :param env: a :class:`BeliefObservation` (possibly wrapped further).
    :param costs: the cost matrix the verdict minimises (default: the environment's).
    """

    def __init__(self, env: gym.Env, costs: TaskCosts | None = None) -> None:
        gym.utils.RecordConstructorArgs.__init__(self, costs=costs)  # env.spec
        gym.ActionWrapper.__init__(self, env)
        self.costs = costs if costs is not None else env.unwrapped.costs
        self.action_space = spaces.Discrete(2)

    def action(self, action) -> int:
        if not self.action_space.contains(action):
            raise ValueError(f"invalid action {action!r}: expected 0 (wait) or 1 (commit)")
        ready = self.env.get_wrapper_attr("ready")
        return halt_action(int(action), self.env.get_wrapper_attr("proba"), ready, self.costs)


def halt_action(
    halt: int, proba: np.ndarray, ready: bool = True, costs: TaskCosts = DEFAULT_COSTS
) -> int:
    """The environment's action for a halting decision on belief ``proba``.

    Like the other classifier policies, a commit on a belief that rests on no evidence yet
    (``ready`` False) counts as waiting.
    """
    return verdict_action(int(bayes_verdict(proba, costs)[0])) if halt and ready else WAIT


def make_env(
    dataset: Dataset,
    config: RLConfig,
    belief: Belief | None = None,
    split: str = "train",
    episodes: Sequence[str] | None = None,
) -> VecEnv:
    """Vectorised ``CollarScrew-v0`` replaying ``dataset``'s ``split``, as ``config`` observes it.

    :param dataset: the whole dataset (its training split gives the normalisation).
    :param config: what the agent observes, how many copies, the seed.
    :param belief: the classifier's calibrated belief (``"belief"`` observation).
    :param split: the split replayed.
    :param episodes: only these ids of the split (:class:`~agents.common.wrappers.ReplaySubset`).
    """
    if config.observation == "belief" and belief is None:
        raise ValueError("the belief observation needs the classifier's belief")

    def wrap(env: gym.Env) -> gym.Env:
        if episodes is not None:
            env = ReplaySubset(env, episodes)
        if config.observation == "belief":
            env = BeliefObservation(env, belief)
        return HaltingActions(env) if config.actions == "halt" else env

    return make_vec_env(
        "CollarScrew-v0",
        n_envs=config.n_envs,
        seed=config.resolved().env_seed,
        env_kwargs={
            "dataset": dataset,
            "split": split,
            "stride": config.stride,
            "window": config.window,
        },
        wrapper_class=wrap,
    )


def train(
    dataset: Dataset,
    config: RLConfig,
    out: str | Path,
    belief: Belief | None = None,
    episodes: Sequence[str] | None = None,
    progress_bar: bool = True,
) -> BaseAlgorithm:
    """Train an agent on ``dataset``'s training split; write the config, the episodes'
    ids, checkpoints, TensorBoard logs, the model.

    :param dataset: the whole dataset.
    :param config: what to train (``env_id`` ``"CollarScrew-v0"``).
    :param out: folder for ``rl.json``, ``episodes.json`` (the dataset's folder and the ids
        learned on), ``model.zip``, ``checkpoints/`` and ``tensorboard/``.
    :param belief: the classifier's calibrated belief (``"belief"`` observation).
    :param episodes: learn on these ids of the training split only (the validation episodes
        for the belief agent); None: the whole training split.
    :param progress_bar: show SB3's progress bar.
    :return: the trained model.
    """
    if config.env_id != "CollarScrew-v0":
        raise ValueError(f"agents.rl trains on CollarScrew-v0, not {config.env_id}")
    env = make_env(dataset, config, belief, "train", episodes)
    ids = episode_ids(env) if episodes is None else list(episodes)
    model = learn(config, env, out, progress_bar, episodes=ids, dataset=dataset.root)
    env.close()
    return model


#: The classifier a belief agent was trained on, beside its ``rl.json``.
CLASSIFIER_FILE = "classifier.json"


def record_classifier(
    folder: str | Path, artifact: Artifact, path: str | Path | None, belief: Belief
) -> None:
    """Write which classifier a belief agent in ``folder`` learned on (its fingerprint) and
    the calibration of the belief it observed.

    :param folder: the agent's run folder.
    :param artifact: the classifier whose belief the agent observed.
    :param path: where the artifact was read from, for the message (None: not saved).
    :param belief: the calibrated belief it observed (its temperature and bias are saved).
    """
    record = {
        "fingerprint": artifact.fingerprint(),
        "path": None if path is None else str(path),
        "calibration": {
            "temperature": belief.temperature,
            "bias": None if belief.bias is None else belief.bias.tolist(),
        },
    }
    (Path(folder) / CLASSIFIER_FILE).write_text(json.dumps(record, indent=2) + "\n")


def recorded_belief(folder: str | Path, factory: Callable[[], Scorer]) -> Belief | None:
    """The belief a belief agent learned on: ``factory``'s scorer with the calibration its
    folder records (None for a run saved before the calibration was recorded).

    :raises ValueError: naming the file when it is not JSON, or its calibration is not a
        temperature and a bias.
    """
    path = run_folder(folder) / CLASSIFIER_FILE
    if not path.is_file():
        return None
    try:
        record = json.loads(path.read_text())
        calibration = record.get("calibration")
        if calibration is None:
            return None
        return Belief(factory, float(calibration["temperature"]), calibration["bias"])
    except (AttributeError, KeyError, TypeError, ValueError) as error:
        raise ValueError(f"{path}: not a record of a calibration ({error!r})") from None


def check_classifier(folder: str | Path, artifact: Artifact) -> bool:
    """Refuse to play a belief agent on another classifier's belief than it learned on.

    :param folder: the agent's run folder (or a model file in it).
    :param artifact: the classifier the agent would be played with.
    :return: whether the folder records its classifier (False: a run saved before the
        record, which passes unchecked).
    :raises ValueError: when ``folder`` records another classifier.
    """
    path = run_folder(folder) / CLASSIFIER_FILE
    if not path.is_file():
        return False
    try:
        record = json.loads(path.read_text())
        fingerprint = record["fingerprint"]
    except (ValueError, KeyError, TypeError) as error:
        raise ValueError(f"{path}: not a record of a classifier ({error!r})") from None
    if fingerprint != artifact.fingerprint():
        raise ValueError(
            f"{path}: the agent learned on the belief of another classifier "
            f"({record.get('path') or 'not saved'}); play it with that one, or train an agent "
            "on this classifier (agents train-rl)"
        )
    return True


class RLPolicy(VerdictPolicy):
    """A trained SB3 model behind the common policy interface.

    :param model: the trained model.
    :param config: its configuration (which observation it was trained on).
    :param belief: the classifier's calibrated belief, for the ``"belief"`` observation.
    :param env: the environment it acts on.
    """

    name = "rl"

    def __init__(
        self, model: BaseAlgorithm, config: RLConfig, belief: Belief | None = None, env=None
    ) -> None:
        if config.observation == "belief" and belief is None:
            raise ValueError(
                "an agent trained on the belief observation needs the classifier's belief"
            )
        self.model = model
        self.config = config
        self.belief = belief
        self.needs_stream = config.observation == "belief"
        super().__init__(env)

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        if self.config.observation == "window":
            trained = tuple(self.model.observation_space["signals"].shape)
            shown = tuple(np.shape(observation["signals"])[-2:])
            if shown != trained:
                raise ValueError(
                    f"the agent learned on windows of {trained[0]} samples of {trained[1]} "
                    f"channels (its rl.json: window {self.config.window}); the environment "
                    f"shows {shown[0]} of {shown[1]}: build it with the agent's window and channels"
                )
            actions, _ = self.model.predict(observation, deterministic=deterministic)
            return (int(actions) if np.ndim(actions) == 0 else actions), state
        return super().predict(observation, state, episode_start, deterministic)

    def act(self, state: StreamState, new_rows: np.ndarray, elapsed: float, index: int) -> int:
        proba = self.belief(state)
        action, _ = self.model.predict(belief_features(proba, elapsed), deterministic=True)
        if self.config.actions == "verdict":
            return int(action)
        ready = self.belief.ready(state)
        return halt_action(int(action), proba, ready, env_attribute(self.env, "costs", index))
