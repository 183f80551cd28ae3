"""The ``CollarScrew-v0`` environment: decide early whether a screwing attempt will succeed."""

from __future__ import annotations

from collections.abc import Sequence
from os import PathLike
from typing import TYPE_CHECKING, Any, Literal

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from collar_gym.costs import DEFAULT_COSTS, MOUNTED, TaskCosts
from collar_gym.data import CLASSES, Dataset, Episode, check_split, resolve_channels
from collar_gym.data.value_checks import real_number
from collar_gym.envs.actions import N_ACTIONS, WAIT, action_index, action_verdict
from collar_gym.envs.sources import (
    AttemptSource,
    ReplaySource,
    SimSource,
    load_source_dataset,
    split_positions,
)

if TYPE_CHECKING:
    from collar_gym.simulation import SimParams

#: An observation: ``{"signals": (window, C) float32, "elapsed": (1,) float32}``.
Observation = dict[str, np.ndarray]
#: The observation's bounds: any finite float32 (finite bounds keep the checkers quiet).
FLOAT_MAX = float(np.finfo(np.float32).max)
#: The keys ``reset(options=...)`` reads; any other is refused.
RESET_OPTIONS: tuple[str, ...] = ("episode",)


def _positive_int(value: Any) -> bool:
    """An integer, or an integral float, of at least 1."""
    return real_number(value) and int(value) == value and value >= 1


def check_reset_options(options: Any, accepted: Sequence[str]) -> dict[str, Any]:
    """A copy of ``reset``'s ``options`` (empty for None), or an error naming what is wrong.

    :param options: what ``reset(options=...)`` was given.
    :param accepted: the keys the environment reads.
    :raises ValueError: for anything but a dict or None, or a key not in ``accepted`` (a
        misspelt key would otherwise be ignored, and the reset do something else).
    """
    if options is None:
        return {}
    names = ", ".join(repr(k) for k in accepted)
    if not isinstance(options, dict):
        raise ValueError(f"options={options!r}: expected a dict (keys {names}) or None")
    unknown = [k for k in options if k not in accepted]
    if unknown:
        raise ValueError(
            f"unknown reset option(s) {', '.join(repr(k) for k in unknown)}: the accepted "
            f"ones are {names}"
        )
    return dict(options)


class CollarScrewEnv(gym.Env[Observation, int]):
    """
    ## Description
    A robot screws an aeronautical collar onto a pin; the attempt ends mounted, not mounted
    or jammed. The environment streams the attempt's force/torque recording one step at a
    time and the agent decides, at every step, whether to keep watching or to commit to a
    verdict on the outcome. A committed "not mounted" or "jammed" means the robot aborts;
    "mounted" means it finishes and moves on. A wrong verdict is expensive (a jam passed as
    mounted leaves a damaged pin in the structure), waiting costs cycle time, and screwing
    on after a jam has started galls the thread: the task is to commit as early as the
    evidence allows. The costs are those of :class:`~collar_gym.costs.TaskCosts`, the same
    the classifiers are evaluated with.

    Two sources of episodes (:mod:`collar_gym.envs.sources`): ``"replay"`` replays recorded
    (or previously simulated) episodes of a dataset in the public layout; ``"sim"`` runs
    the MuJoCo simulator of :mod:`collar_gym.simulation` live, a new attempt at every reset.

    ## Action Space
    ``Discrete(4)`` (:mod:`collar_gym.envs.actions`):

    | Num | Action                                  |
    |-----|-----------------------------------------|
    | 0   | wait: observe ``stride`` more samples    |
    | 1   | commit "mounted" (the robot finishes)    |
    | 2   | commit "not mounted" (the robot aborts)  |
    | 3   | commit "jammed" (the robot aborts)       |

    A verdict's class index is ``action - 1`` (:data:`~collar_gym.data.CLASSES` order).

    ## Observation Space
    ``Dict`` of two entries:

    | Key       | Space                                | Content                                          |
    |-----------|--------------------------------------|--------------------------------------------------|
    | "signals" | ``Box(-F, F, (window, C), float32)`` | the last ``window`` samples of the C channels, newest in the last row |
    | "elapsed" | ``Box(0, F, (1,), float32)``         | seconds from the recording's first sample to its newest one |

    ``F`` is the largest float32 (:data:`FLOAT_MAX`): the values are unbounded in
    principle, and finite bounds keep Gymnasium's checker from warning about infinite ones.
    The columns of ``signals`` are the chosen channels in the order of ``channels``; the
    groups (:data:`~collar_gym.data.CHANNEL_GROUPS`) and units
    (:data:`~collar_gym.data.UNITS`) are those of :mod:`collar_gym.data.channels`:

    | Channel | Unit  | Groups          | Quantity                                               | In the simulator         |
    |---------|-------|-----------------|--------------------------------------------------------|--------------------------|
    | `x`     | mm    | all             | tool position, x (the collar's bottom face)            | flange slide joint x     |
    | `y`     | mm    | all             | tool position, y (the collar's bottom face)            | flange slide joint y     |
    | `z`     | mm    | all             | tool position, z (the collar's bottom face)            | flange slide joint z     |
    | `rotx`  | deg   | all             | tool orientation about x                               | 0 (not modelled)         |
    | `roty`  | deg   | all             | tool orientation about y                               | 0 (not modelled)         |
    | `rotz`  | deg   | ft+rot, all     | the screwing angle (KUKA "A")                          | wrist hinge              |
    | `fx`    | N     | ft, ft+rot, all | force along the sensor's x axis                        | `ft_force` on `ft_site`  |
    | `fy`    | N     | ft, ft+rot, all | force along the sensor's y axis                        | `ft_force` on `ft_site`  |
    | `fz`    | N     | ft, ft+rot, all | force along the sensor's z axis (towards the collar)   | `ft_force` on `ft_site`  |
    | `mx`    | N·m   | ft, ft+rot, all | moment about the sensor's x axis                       | `ft_torque` on `ft_site` |
    | `my`    | N·m   | ft, ft+rot, all | moment about the sensor's y axis                       | `ft_torque` on `ft_site` |
    | `mz`    | N·m   | ft, ft+rot, all | moment about the sensor's z axis (the screwing torque) | `ft_torque` on `ft_site` |
    | `vx`    | mm/s  | all             | velocity, x                                            | flange slide joint x     |
    | `vy`    | mm/s  | all             | velocity, y                                            | flange slide joint y     |
    | `vz`    | mm/s  | all             | velocity, z                                            | flange slide joint z     |
    | `vrotx` | deg/s | all             | angular velocity about x                               | 0 (not modelled)         |
    | `vroty` | deg/s | all             | angular velocity about y                               | 0 (not modelled)         |
    | `vrotz` | deg/s | all             | angular velocity of the screwing axis                  | wrist hinge              |

    Forces and moments are the wrist F/T sensor's, in its frame: in the simulator the
    ``force`` and ``torque`` sensors on the site ``ft_site`` of
    ``collar_gym/simulation/assets/collar_pin.xml``, tared in the air, with modelled bias,
    drift and noise. The README's "Signs and frames" gives the signs and the work frame.

    Each channel is normalised as ``(x - mean) / std`` with per-channel statistics of the
    training split (:attr:`mean`, :attr:`std`, :attr:`channels`; ``x = z * std + mean``
    inverts it). Rows before the first sample are zeros. The space works as is with
    Stable-Baselines3's ``MultiInputPolicy`` and with ``FlattenObservation`` (then also
    with ``NormalizeObservation``, which needs a ``Box``). Through wrappers, read the
    statistics with ``env.get_wrapper_attr("mean")``. Replay precomputes the normalised,
    zero-padded samples of every episode in one float32 table (:mod:`collar_gym.envs.replay`),
    so a step is a slice of it; for a dataset folder the table is stored beside the
    folder's dataset cache entry and memory-mapped, shared by every process replaying it.

    ## Rewards
    The reward is minus the task's cost, in three terms reported in ``info``:

    - *cost_verdict*: ``matrix[true outcome, verdict]`` on the step that decides (default
      matrix: jam called mounted 10, failed mount called mounted 5, jam called not mounted
      3, false alarm 2, failed mount called jammed 0.5, right verdict 0; derived from
      :class:`~collar_gym.costs.LineCosts`, whose pin-level form ``CollarScrewLine-v0`` uses).
    - *cost_time*: ``time_cost`` per second of recording observed by a *wait* step (the
      line's cycle time); deciding itself takes no time.
    - *cost_damage*: ``damage_cost`` per second between the episode's ``jam_onset`` event
      (where known: simulated jams; recorded data carries none) and the decision, charged
      on the step that decides, so the reward never reveals a jam before the verdict.

    ``reward = -(cost_verdict + cost_time + cost_damage)``; an episode's return is minus
    ``matrix[true, verdict] + time_cost * decision_time + damage_cost * max(0,
    decision_time - jam_onset)``. Time and damage stop at the decision, an accept's too:
    the rest of an accepted recording is not charged here, where the pin level
    (:meth:`LineCosts.attempt_cost <collar_gym.costs.LineCosts.attempt_cost>`,
    ``CollarScrewLine-v0``) charges an accepted attempt's time and damage to its end.

    ## Starting State
    ``reset`` starts an episode with its first sample seen: ``signals`` is zeros but for
    its last row, ``elapsed`` is 0. Replay draws the episodes of the split in a random
    order, a new permutation of the split each pass, from the environment's RNG;
    ``reset(options={"episode": i_or_id})`` picks one by integer position in
    :attr:`dataset` or by id instead (``None``: the next one of the order); ``"episode"`` is
    the one option, any other key is refused (a misspelt one would replay another episode).
    The simulator draws each attempt's conditions (misalignment, friction, thread...) from the
    environment's RNG. ``reset(seed=s)`` reproduces the sequence of episodes and
    observations exactly, for both sources. ``reset``'s ``info`` holds ``phase``,
    ``episode_id`` and ``elapsed``.

    ## Episode End
    ### Termination
    The episode terminates (``terminated=True``) when the agent commits to a verdict, or
    when it waits at the end of the recording: the robot has finished, which counts as an
    accepted "mounted" and is charged so (``info["committed"]`` is then False). With
    ``stride > 1`` the last wait before the end stops at the last sample. Every step's
    ``info`` holds the three cost terms, ``phase`` (the process phase at the newest sample,
    ``"unknown"`` for recordings without phase labels), ``episode_id`` and ``elapsed``; the
    terminating step's also ``outcome`` (the true class name), ``verdict``,
    ``decision_time`` (seconds, the ``elapsed`` of the decision) and ``committed``.
    Stepping again before ``reset`` raises.

    ### Truncation
    The environment never truncates: an episode always ends by the task's own rule, within
    the recording's length (a simulated attempt's protocol is bounded too), and the
    registration sets no ``max_episode_steps``. ``truncated`` only comes from wrappers such
    as ``TimeLimit``.

    ## Arguments
    ```python
    import gymnasium as gym
    env = gym.make("collar_gym:CollarScrew-v0", source="replay", split="train", stride=4)
    ```

    | Parameter     | Type                  | Default     | Description |
    |---------------|-----------------------|-------------|-------------|
    | `source`      | str                   | `"replay"`  | `"replay"`: episodes of `dataset`; `"sim"`: live MuJoCo simulation |
    | `dataset`     | str, path, `Dataset` or None | `None` | episodes to replay (a folder in the public layout or a `Dataset`); None: `$COLLAR_GYM_DATA` or the embedded simulated dataset. For `"sim"` it only provides the normalisation statistics |
    | `split`       | str                   | `"train"`   | `"train"`, `"test"` or `"all"` of the dataset's seeded stratified 80/20 split (replay; checked for `"sim"` too, which replays nothing) |
    | `channels`    | str or list of str    | `"ft"`      | a channel group (`"ft"`, `"ft+rot"`, `"all"`) or channel names (see the table above) |
    | `window`      | int                   | `64`        | samples per observation: 0.77 s at 12 ms, about the span of a torque blip or of a thread start dropping in, and short enough for a small MLP |
    | `stride`      | int                   | `1`         | samples a *wait* advances (1 = one 12 ms RSI cycle); larger values shorten episodes for RL |
    | `costs`       | `TaskCosts` or None   | `None`      | cost matrix and time weights; None: :data:`~collar_gym.costs.DEFAULT_COSTS` |
    | `time_cost`   | float or None         | `None`      | cost per second waited (a finite non-negative number, not a bool, as `TaskCosts` checks); None: `costs.time_cost` (0.005 by default: a 60 s recording costs 0.3, under a sixth of a false alarm) |
    | `damage_cost` | float or None         | `None`      | cost per second screwed after a jam's onset (checked as `time_cost`); None: `costs.damage_cost` (0.1 by default: 20 s on a jam cost a false alarm) |
    | `sim_params`  | `SimParams` or None   | `None`      | protocol and model parameters of the simulator (`"sim"` only); None: the lab's protocol |
    | `render_mode` | str or None           | `None`      | `"rgb_array"`: replay draws the signals seen so far with the decision marked; sim renders the MuJoCo scene (the decision's once the episode is over) |

    The normalisation statistics always come from the training split of `dataset`, whatever
    `split` is replayed; for `"sim"` with `dataset=None` that is the default (simulated)
    dataset's, so a policy sees the same scale live and in replay.

    ## Vectorized environment
    The registered vector entry point, :class:`~collar_gym.envs.vector.CollarScrewVectorEnv`,
    steps n of these environments in one process and batches them into preallocated arrays,
    faster than Gymnasium's generic ``SyncVectorEnv``; ``gym.make_vec`` builds it by default:

    ```python
    import gymnasium as gym
    envs = gym.make_vec("collar_gym:CollarScrew-v0", num_envs=4, stride=25)
    # CollarScrewVectorEnv(CollarScrew-v0, num_envs=4); vectorization_mode="sync" gives
    # SyncVectorEnv(CollarScrew-v0, num_envs=4), "async" AsyncVectorEnv (one process each)
    obs, infos = envs.reset(seed=0)  # environment i is seeded with 0 + i
    obs, rewards, terminations, truncations, infos = envs.step(envs.action_space.sample())
    ```

    Both use ``NEXT_STEP`` autoreset: the step after an episode ends resets that
    environment (reward 0). Tested: ``CollarScrewVectorEnv`` gives ``SyncVectorEnv``'s
    observations, rewards, terminations, truncations and infos (with their ``_key`` masks)
    step for step through autoresets, and truncates as it does under ``max_episode_steps``
    (``tests/test_env_vector.py``); as there, ``reset(options={"reset_mask": mask})`` resets
    only the environments a (num_envs,) bool array selects, and ``step`` refuses another
    number of actions than ``num_envs``. ``"sync"`` and
    ``"async"`` run with seeded resets (``tests/test_env_conformance.py``). The async
    workers memory-map one shared table for a dataset folder. Gymnasium refuses
    ``gym.make_vec(..., wrappers=[...])`` with the native vector env (its default mode
    here); ``vectorization_mode="sync"`` (or ``"async"``) wraps each copy.

    ## Citation
    The task, its data and its classifiers follow the paper (README, "Citing"):

    ```bibtex
    @article{lahr2025failure,
      title   = {Improving Failure Prediction in Aircraft Fastener Assembly Using Synthetic Data in Imbalanced Datasets},
      author  = {Lahr, Gustavo J. G. and others},
      journal = {arXiv preprint arXiv:2505.03917},
      year    = {2025}
    }
    ```

    ## Version History
    * v0: Initial version. Fixed since: with ``source="sim"``, ``info["phase"]`` is the
      newest sample's phase, as in replay (it was the next sample's); ``played_episode()``
      on a running simulated attempt plays a copy out and leaves the attempt running (it
      ended it, the next wait then ending the episode as an accepted "mounted");
      ``split`` is checked for ``source="sim"`` too; ``reset`` refuses option keys other
      than ``"episode"`` (they were ignored); ``channels`` given as bytes is refused as
      not a channel group or list (the message named channels ``[102, 116]``);
      ``time_cost`` and ``damage_cost`` refuse bools and non-numbers by name; ``at_end``,
      ``in_contact`` and ``played_episode()`` before the first ``reset`` raise a
      ``RuntimeError`` saying so; the native vector env honours ``options["reset_mask"]``
      (it reset every environment), refuses a wrong number of actions (extra ones were
      dropped), takes its ``metadata`` from its copies as ``SyncVectorEnv`` does
      (``render_fps`` follows the stride; it kept 30) and refuses a ``num_envs`` below 1
      by name (it failed with an ``IndexError``); a stored replay table whose statistics
      have another number of channels is rebuilt with a warning (they were served as
      :attr:`mean` and :attr:`std`); with ``source="sim"`` and a ``time_jitter``,
      ``elapsed`` is the newest sample's stamp as the played episode holds it (it was the
      nominal clock, up to half a period off, and accepting at the end charged a negative
      time).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(
        self,
        source: Literal["replay", "sim"] = "replay",
        dataset: str | PathLike[str] | Dataset | None = None,
        split: Literal["train", "test", "all"] = "train",
        channels: str | Sequence[str] = "ft",
        window: int = 64,
        stride: int = 1,
        costs: TaskCosts | None = None,
        time_cost: float | None = None,
        damage_cost: float | None = None,
        sim_params: SimParams | None = None,
        render_mode: str | None = None,
    ) -> None:
        if source not in ("replay", "sim"):
            raise ValueError(f"unknown source {source!r}: expected 'replay' or 'sim'")
        check_split(split)  # for both sources: the live one takes no split, but a typo is one
        for name, value in (("window", window), ("stride", stride)):
            if not _positive_int(value):
                raise ValueError(f"{name} must be a positive integer, got {value!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"unknown render_mode {render_mode!r}: expected None or 'rgb_array'")
        # bytes are a Sequence too, of integers: refused here, not as "channels [102, 116]"
        if not isinstance(channels, (str, Sequence)) or isinstance(channels, bytes):
            raise ValueError(
                f"channels={channels!r}: expected a channel group name or a list of channel names"
            )
        if not (dataset is None or isinstance(dataset, (str, PathLike, Dataset))):
            raise ValueError(f"dataset={dataset!r}: expected a folder path, a Dataset or None")
        if not (costs is None or isinstance(costs, TaskCosts)):
            raise ValueError(f"costs={costs!r}: expected a TaskCosts or None")
        if sim_params is not None:
            from collar_gym.simulation import SimParams  # the simulator only when asked for

            if source != "sim" or not isinstance(sim_params, SimParams):
                raise ValueError(
                    f"sim_params={sim_params!r}: expected a SimParams, with source='sim'"
                )
        costs = costs if costs is not None else DEFAULT_COSTS
        # TaskCosts checks the overrides (numbers, not bools, finite, non-negative)
        self.costs = TaskCosts(
            matrix=costs.matrix,
            time_cost=costs.time_cost if time_cost is None else time_cost,
            damage_cost=costs.damage_cost if damage_cost is None else damage_cost,
        )
        self._matrix: list[list[float]] = self.costs.matrix.tolist()
        self._time_cost = self.costs.time_cost
        self.source = source
        self.window = int(window)
        self.stride = int(stride)
        self.render_mode = render_mode

        data, cache_entry = load_source_dataset(dataset)
        self.channels: tuple[str, ...] = resolve_channels(channels)
        try:
            train = data.subset(split_positions(data, "train"))
        except ValueError as error:
            if split == "train" or len(data) == 0:
                raise
            # the replayed split may exist: say why the training split is needed all the same
            raise ValueError(
                f"{error}; the observation statistics come from the 'train' split whatever "
                f"split is replayed (split={split!r} here)"
            ) from error
        self._source: AttemptSource = (
            ReplaySource(data, cache_entry, train, split, self.channels, self.window, self.stride)
            if source == "replay"
            else SimSource(
                train, self.channels, self.window, self.stride, sim_params, render_mode is not None
            )
        )
        #: the episodes replayed (None for the live source)
        self.dataset: Dataset | None = self._source.dataset
        self.normaliser = self._source.normaliser
        #: per-channel statistics of the observation, float32 (C,): ``x = z * std + mean``
        self.mean = self.normaliser.mean_.astype(np.float32)
        self.std = self.normaliser.std_.astype(np.float32)
        fps = max(1, round(1.0 / (self.period * self.stride)))
        self.metadata = {**self.metadata, "render_fps": fps}

        self.action_space = spaces.Discrete(N_ACTIONS)
        self.observation_space = spaces.Dict(
            {
                "signals": spaces.Box(
                    -FLOAT_MAX, FLOAT_MAX, (self.window, len(self.channels)), np.float32
                ),
                "elapsed": spaces.Box(0.0, FLOAT_MAX, (1,), np.float32),
            }
        )
        self._over = True
        self._verdict: str | None = None
        self._episode_id: str | None = None

    # ---- episode flow -------------------------------------------------------------------

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Observation, dict[str, Any]]:
        """Start an episode; ``options={"episode": position_or_id}`` picks one (replay).

        :param seed: seeds the environment's RNG (the order of replay, the simulator's draws).
        :param options: None, or ``{"episode": position_or_id}``; any other key is refused.
        :raises ValueError: for an unknown option or an episode the split does not hold.
        """
        self._over = True  # until the source has started an attempt (it may refuse the options)
        choice = check_reset_options(options, RESET_OPTIONS).get("episode")
        super().reset(seed=seed)
        source = self._source
        self._episode_id = source.start(self.np_random, choice, seed is not None)
        self._over = False
        self._verdict = None
        info = {"phase": source.phase(), "episode_id": self._episode_id, "elapsed": source.elapsed}
        return self._observation(), info

    def step(
        self, action: int | np.integer
    ) -> tuple[Observation, float, bool, bool, dict[str, Any]]:
        if self._over:
            raise RuntimeError(
                "no episode is running (it ended with a verdict or the end of the recording, "
                "or reset() was never called): call reset() first"
            )
        if action.__class__ is not int or not 0 <= action < N_ACTIONS:  # fast path: a plain int
            action = action_index(action)
        source = self._source
        if action == WAIT and not source.at_end():
            before = source.elapsed
            source.advance()
            cost_time = self._time_cost * (source.elapsed - before)
            info = {
                "cost_verdict": 0.0,
                "cost_time": cost_time,
                "cost_damage": 0.0,
                "phase": source.phase(),
                "episode_id": self._episode_id,
                "elapsed": source.elapsed,
            }
            return self._observation(), -cost_time, False, False, info
        # a verdict, or waiting past the last sample: the robot finishes, an accepted "mounted"
        verdict = action_verdict(action) if action != WAIT else MOUNTED
        phase = source.phase()  # before the simulator plays the rest of the attempt out
        label, jam_onset = source.conclude()
        cost_verdict = self._matrix[label][verdict]
        decided_at = source.t0 + source.elapsed  # on the episode's clock, the one events use
        cost_damage = (
            0.0 if jam_onset is None else self.costs.damage_cost * max(0.0, decided_at - jam_onset)
        )
        self._over = True
        self._verdict = CLASSES[verdict]
        info = {
            "cost_verdict": cost_verdict,
            "cost_time": 0.0,
            "cost_damage": cost_damage,
            "phase": phase,
            "episode_id": self._episode_id,
            "elapsed": source.elapsed,
            "outcome": CLASSES[label],
            "verdict": self._verdict,
            "decision_time": source.elapsed,
            "committed": action != WAIT,
        }
        return self._observation(), -(cost_verdict + cost_damage), True, False, info

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode: pass render_mode='rgb_array'")
            return None
        self.require_episode("render()")
        return self._source.frame(self._verdict, self._over)

    def require_episode(self, what: str) -> None:
        """Refuse to read the attempt before the first ``reset``, with a message naming ``what``.

        :param what: what was asked for (``"render()"``, ``"at_end"``...).
        :raises RuntimeError: before the first episode has started.
        """
        if self._episode_id is None:
            raise RuntimeError(f"{what} needs an episode and none has started: call reset() first")

    def _observation(self) -> Observation:
        elapsed = np.array([self._source.elapsed], dtype=np.float32)
        return {"signals": self._source.signals(), "elapsed": elapsed}

    # ---- what baselines may read besides the observation (the oracle, full-length) ------

    @property
    def episode(self) -> Episode | None:
        """The recorded episode being replayed (None for the live source)."""
        return self._source.current_episode()

    @property
    def at_end(self) -> bool:
        """Whether the latest observation shows the recording's last sample.

        :raises RuntimeError: before the first ``reset``.
        """
        self.require_episode("at_end")
        return self._source.at_end()

    @property
    def period(self) -> float:
        """Seconds between two samples of the streamed episodes."""
        return self._source.period

    @property
    def in_contact(self) -> bool:
        """Whether the newest sample is at or past the first contact (True where unknown).

        :raises RuntimeError: before the first ``reset``.
        """
        self.require_episode("in_contact")
        return self._source.in_contact()

    def episode_position(self, choice: Any, option: str = "episode") -> int:
        """The position in the split of a recorded episode chosen by its position or id
        (replay only), as ``reset(options={option: choice})`` would read it.

        :raises ValueError: naming ``options[option]`` and what it may be.
        """
        return self._source.position(choice, option)

    def played_episode(self) -> Episode:
        """The current attempt's whole episode: the recording, or the simulated attempt
        played out to its end as if nobody intervened (what its outcome is read from).

        Read-only: while a simulated attempt still runs, a copy of it is played out (once per
        attempt) and the attempt goes on where it was.

        :raises RuntimeError: before the first ``reset``.
        """
        self.require_episode("played_episode()")
        return self._source.played_episode()
