"""The ``CollarScrew-v0`` environment: decide early whether a screwing attempt will succeed."""

from __future__ import annotations

from collections.abc import Sequence
from os import PathLike
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from collar_gym.costs import DEFAULT_COSTS, TaskCosts
from collar_gym.data import CLASSES, PHASES, Dataset, Episode, check_split, resolve_channels
from collar_gym.envs.live import LiveWindow
from collar_gym.envs.replay import fit_normaliser, memory_table, shared_table

if TYPE_CHECKING:
    from collar_gym.simulation import SimParams

#: Action meanings, in action order.
ACTIONS: tuple[str, ...] = ("wait",) + CLASSES
N_ACTIONS = len(ACTIONS)
WAIT = 0
#: The observation's bounds: any finite float32 (finite bounds keep the checkers quiet).
FLOAT_MAX = float(np.finfo(np.float32).max)


class CollarScrewEnv(gym.Env):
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

    Two sources of episodes: ``"replay"`` replays recorded (or previously simulated)
    episodes of a dataset in the public layout; ``"sim"`` runs the MuJoCo simulator of
    :mod:`collar_gym.simulation` live, a new attempt at every reset.

    ## Action Space
    ``Discrete(4)``:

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

    Each channel is normalised as ``(x - mean) / std`` with per-channel statistics of the
    training split (:attr:`mean`, :attr:`std`, :attr:`channels`; ``x = z * std + mean``
    inverts it). Rows before the first sample are zeros. With the default ``channels="ft"``
    C = 6: ``fx, fy, fz`` (N) and ``mx, my, mz`` (N·m) in the sensor frame. The space works
    as is with Stable-Baselines3's ``MultiInputPolicy`` and with ``FlattenObservation``
    (then also with ``NormalizeObservation``, which needs a ``Box``). Stable-Baselines3's
    checker advises flattening the 2-D ``signals``; ``MultiInputPolicy`` flattens it itself.
    Through wrappers, read the statistics with ``env.get_wrapper_attr("mean")``.

    Replay precomputes the normalised, zero-padded samples of every episode in one float32
    table, so a step is a slice of it. For a dataset given as a folder (or the default
    dataset) the table is stored once beside the folder's dataset cache entry and
    memory-mapped, shared by every process replaying that folder.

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
    decision_time - jam_onset)``.

    ## Starting State
    ``reset`` starts an episode with its first sample seen: ``signals`` is zeros but for
    its last row, ``elapsed`` is 0. Replay draws the
    episodes of the split in a random order, a new permutation of the split each pass, from
    the environment's RNG; ``reset(options={"episode": i_or_id})`` picks one by integer
    position in :attr:`dataset` or by id instead (``None``: the next one of the order). The simulator draws each attempt's conditions
    (misalignment, friction, thread...) from the environment's RNG. ``reset(seed=s)``
    reproduces the sequence of episodes and observations exactly, for both sources.

    ## Episode End
    The episode terminates (``terminated=True``) when the agent commits to a verdict, or
    when it waits at the end of the recording: the robot has finished, which counts as an
    accepted "mounted" and is charged so (``info["committed"]`` is then False). An episode
    thus always ends by the task's own rule; the environment never truncates (``truncated``
    only comes from wrappers such as ``TimeLimit``). Stepping again before ``reset`` raises.
    At the end ``info`` also holds ``outcome`` (the true class name), ``verdict``,
    ``decision_time`` (seconds, the ``elapsed`` of the decision) and ``committed``. Every
    step's ``info`` holds the three cost terms, ``phase`` (the process phase at the newest
    sample, ``"unknown"`` for recordings without phase labels), ``episode_id`` and
    ``elapsed``; ``reset``'s the last three. With ``stride > 1`` the last wait before the
    end stops at the last sample.

    ## Arguments
    ```python
    import gymnasium as gym
    env = gym.make("collar_gym:CollarScrew-v0", source="replay", split="train", stride=4)
    ```

    | Parameter     | Type                  | Default     | Description |
    |---------------|-----------------------|-------------|-------------|
    | `source`      | str                   | `"replay"`  | `"replay"`: episodes of `dataset`; `"sim"`: live MuJoCo simulation |
    | `dataset`     | str, path, `Dataset` or None | `None` | episodes to replay (a folder in the public layout or a `Dataset`); None: `$COLLAR_GYM_DATA` or the embedded simulated dataset. For `"sim"` it only provides the normalisation statistics |
    | `split`       | str                   | `"train"`   | `"train"`, `"test"` or `"all"` of the dataset's seeded stratified 80/20 split (replay) |
    | `channels`    | str or list of str    | `"ft"`      | a channel group (`"ft"`, `"ft+rot"`, `"all"`) or channel names |
    | `window`      | int                   | `64`        | samples per observation: 0.77 s at 12 ms, about the span of a torque blip or of a thread start dropping in, and short enough for a small MLP |
    | `stride`      | int                   | `1`         | samples a *wait* advances (1 = one 12 ms RSI cycle); larger values shorten episodes for RL |
    | `costs`       | `TaskCosts` or None   | `None`      | cost matrix and time weights; None: :data:`~collar_gym.costs.DEFAULT_COSTS` |
    | `time_cost`   | float or None         | `None`      | cost per second waited; None: `costs.time_cost` (0.005 by default: a 60 s recording costs 0.3, under a sixth of a false alarm) |
    | `damage_cost` | float or None         | `None`      | cost per second screwed after a jam's onset; None: `costs.damage_cost` (0.1 by default: 20 s on a jam cost a false alarm) |
    | `sim_params`  | `SimParams` or None   | `None`      | protocol and model parameters of the simulator (`"sim"` only); None: the lab's protocol |
    | `render_mode` | str or None           | `None`      | `"rgb_array"`: replay draws the signals seen so far with the decision marked; sim renders the MuJoCo scene |

    The normalisation statistics always come from the training split of `dataset`, whatever
    `split` is replayed; for `"sim"` with `dataset=None` that is the default (simulated)
    dataset's, so a policy sees the same scale live and in replay.

    `gym.make_vec("CollarScrew-v0", n)` builds :class:`~collar_gym.envs.vector.CollarScrewVectorEnv`,
    which batches n of these environments faster than Gymnasium's `SyncVectorEnv`.

    ## Version History
    * v0: Initial version.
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
        if int(window) != window or window < 1:
            raise ValueError(f"window must be a positive integer, got {window!r}")
        if int(stride) != stride or stride < 1:
            raise ValueError(f"stride must be a positive integer, got {stride!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"unknown render_mode {render_mode!r}: expected None or 'rgb_array'")
        costs = costs if costs is not None else DEFAULT_COSTS
        self.costs = TaskCosts(
            matrix=costs.matrix,
            time_cost=costs.time_cost if time_cost is None else float(time_cost),
            damage_cost=costs.damage_cost if damage_cost is None else float(damage_cost),
        )
        self._matrix: list[list[float]] = self.costs.matrix.tolist()
        self._time_cost = self.costs.time_cost
        self.source = source
        self._replay = source == "replay"  # the per-step branches test a bool
        self.window = int(window)
        self.stride = int(stride)
        self.render_mode = render_mode

        data, cache_entry = _load(dataset)
        self.channels: tuple[str, ...] = resolve_channels(channels)
        train = data.subset(_split_positions(data, "train"))
        if source == "replay":
            positions = _split_positions(data, split)
            self.dataset = data.subset(positions)
            if cache_entry is None:
                table, self.normaliser = memory_table(data, train, self.channels, self.window)
            else:
                table, self.normaliser = shared_table(
                    data, train, self.channels, self.window, cache_entry
                )
            self._table = table
            self._data = table.data  # read on every step
            # what a reset needs of each episode of the split, looked up once
            self._replay_state = [
                (e, e.id, e.time, float(e.time[0]), e.phases, len(e), int(table.starts[i]),
                 e.label, e.events.get("jam_onset"))
                for i, e in zip(positions, self.dataset, strict=True)
            ]  # fmt: skip
            period = float(np.median([e.period for e in self.dataset]))
        else:
            from collar_gym.simulation import Simulator

            self.dataset = None
            self.normaliser = fit_normaliser(train, self.channels)
            self._simulator = Simulator(sim_params)
            self._live_window = LiveWindow(self.channels, self.normaliser, self.window)
            self._live = None
            period = self._simulator.params.period
        #: per-channel statistics of the observation, float32 (C,): ``x = z * std + mean``
        self.mean = self.normaliser.mean_.astype(np.float32)
        self.std = self.normaliser.std_.astype(np.float32)
        self._period = period
        self.metadata = {**self.metadata, "render_fps": max(1, round(1.0 / (period * self.stride)))}

        self.action_space = spaces.Discrete(N_ACTIONS)
        self.observation_space = spaces.Dict(
            {
                "signals": spaces.Box(
                    -FLOAT_MAX, FLOAT_MAX, (self.window, len(self.channels)), np.float32
                ),
                "elapsed": spaces.Box(0.0, FLOAT_MAX, (1,), np.float32),
            }
        )
        self._order = np.zeros(0, dtype=np.int64)
        self._cursor = 0
        self._over = True
        self._verdict: str | None = None
        self._episode_id: str | None = None
        self._decision_frame: np.ndarray | None = None

    # ---- episode flow -------------------------------------------------------------------

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Start an episode; ``options={"episode": position_or_id}`` picks one (replay)."""
        super().reset(seed=seed)
        if seed is not None:
            self._order = self._order[:0]
            self._cursor = 0
        self._over = False
        self._verdict = None
        if self._replay:
            self._start_replay(self._pick(options))
        else:
            self._start_sim(options)
        obs = self._observation()
        return obs, {
            "phase": self._phase(),
            "episode_id": self._episode_id,
            "elapsed": self._elapsed,
        }

    def step(
        self, action: int | np.integer
    ) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        if self._over:
            raise RuntimeError(
                "no episode is running (it ended with a verdict or the end of the recording, "
                "or reset() was never called): call reset() first"
            )
        if action.__class__ is not int or not 0 <= action < N_ACTIONS:  # fast path: a plain int
            action = _action_index(action)
        if action == WAIT and not self._at_end():
            before = self._elapsed
            self._advance()
            cost_time = self._time_cost * (self._elapsed - before)
            info = {
                "cost_verdict": 0.0,
                "cost_time": cost_time,
                "cost_damage": 0.0,
                "phase": self._phase(),
                "episode_id": self._episode_id,
                "elapsed": self._elapsed,
            }
            return self._observation(), -cost_time, False, False, info
        # a verdict, or waiting past the last sample: the robot finishes, an accepted "mounted"
        verdict = action - 1 if action != WAIT else 0
        phase = self._phase()  # before the simulator plays the rest of the attempt out
        if self.render_mode is not None and self.source == "sim":
            self._decision_frame = self._live.render()
        label, jam_onset = self._outcome()
        cost_verdict = self._matrix[label][verdict]
        decided_at = self._time_of_newest()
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
            "elapsed": self._elapsed,
            "outcome": CLASSES[label],
            "verdict": self._verdict,
            "decision_time": self._elapsed,
            "committed": action != WAIT,
        }
        return self._observation(), -(cost_verdict + cost_damage), True, False, info

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode: pass render_mode='rgb_array'")
            return None
        if self._episode_id is None:
            raise RuntimeError("nothing to render yet: call reset() first")
        if self.source == "replay":
            from collar_gym.envs.rendering import signals_frame  # matplotlib only when drawing

            return signals_frame(self._episode, self.channels, self._seen, self._verdict)
        # after a verdict the simulator has played the attempt out: show the decision's scene
        return self._decision_frame if self._over else self._live.render()

    # ---- replay -------------------------------------------------------------------------

    def _pick(self, options: dict[str, Any] | None) -> int:
        """The position of the next episode: chosen in ``options`` or next in the order."""
        choice = (options or {}).get("episode")
        if choice is not None:  # None: no choice, the next episode of the order
            if isinstance(choice, str):
                return (
                    self.dataset.ids.index(choice)
                    if choice in self.dataset.ids
                    else _no_episode(choice, self.dataset)
                )
            # an integer, never a float, a bool or an array cut down to one
            if isinstance(choice, bool) or not isinstance(choice, (int, np.integer)):
                _no_episode(choice, self.dataset)
            if not 0 <= int(choice) < len(self.dataset):
                _no_episode(choice, self.dataset)
            return int(choice)
        if self._cursor == len(self._order):
            self._order = self.np_random.permutation(len(self.dataset))
            self._cursor = 0
        index = int(self._order[self._cursor])
        self._cursor += 1
        return index

    def _start_replay(self, index: int) -> None:
        (
            self._episode, self._episode_id, self._time, self._t0, phases,
            self._length, self._start, self._label, self._jam_onset,
        ) = self._replay_state[index]  # fmt: skip
        # phase codes as bytes: indexing them is cheaper than indexing a numpy array
        self._phase_codes = None if phases is None else phases.tobytes()
        self._seen = 1
        self._elapsed = 0.0

    # ---- simulation ---------------------------------------------------------------------

    def _start_sim(self, options: dict[str, Any] | None) -> None:
        from collar_gym.simulation import Conditions

        if (options or {}).get("episode") is not None:
            raise ValueError("options['episode'] picks a recorded episode: use source='replay'")
        conditions = Conditions.sample(self.np_random, self._simulator.params)
        self._episode_id = f"sim-{conditions.seed:010d}"
        self._live = self._simulator.start(conditions, self._episode_id)
        self._live_window.clear()
        self._live_window.push(self._live.step())
        self._t0 = 0.0
        self._elapsed = 0.0

    # ---- what baselines may read besides the observation (the oracle, full-length) ------

    @property
    def episode(self) -> Episode | None:
        """The recorded episode being replayed (None for the live source)."""
        return self._episode if self._replay and self._episode_id is not None else None

    @property
    def at_end(self) -> bool:
        """Whether the latest observation shows the recording's last sample."""
        return self._at_end()

    @property
    def period(self) -> float:
        """Seconds between two samples of the streamed episodes."""
        return self._period

    @property
    def in_contact(self) -> bool:
        """Whether the newest sample is at or past the first contact (True where unknown)."""
        if self._replay:
            contact = self._episode.events.get("first_contact")
            return contact is None or self._time_of_newest() >= contact
        return "first_contact" in self._live.events

    def played_episode(self) -> Episode:
        """The current attempt's whole episode: the recording, or the simulated attempt
        played out to its end as if nobody intervened (what its outcome is read from)."""
        return self._episode if self._replay else self._live.finish()

    # ---- source-independent helpers (kept cheap: they run every step) -------------------

    def _at_end(self) -> bool:
        if self._replay:
            return self._seen == self._length
        return self._live.done

    def _advance(self) -> None:
        if self._replay:
            self._seen = min(self._seen + self.stride, self._length)
            self._elapsed = float(self._time[self._seen - 1]) - self._t0
            return
        live, window = self._live, self._live_window
        for _ in range(self.stride):
            window.push(live.step())
            if live.done:
                break
        # the live clock gives the time of the *next* sample
        self._elapsed = (live.n_samples - 1) * self._period

    def _observation(self) -> dict[str, np.ndarray]:
        if self._replay:
            end = self._start + self._seen
            signals = self._data[end - self.window : end].copy()  # a fresh (window, C) array
        else:
            signals = self._live_window.latest()
        return {"signals": signals, "elapsed": np.array([self._elapsed], dtype=np.float32)}

    def _phase(self) -> str:
        if not self._replay:
            return self._live.phase
        return "unknown" if self._phase_codes is None else PHASES[self._phase_codes[self._seen - 1]]

    def _time_of_newest(self) -> float:
        """The newest sample's time on the episode's clock (the one its events use)."""
        return self._t0 + self._elapsed

    def _outcome(self) -> tuple[int, float | None]:
        """The true class index and the jam onset (None if unknown) of the episode."""
        if self._replay:
            return self._label, self._jam_onset
        episode = self._live.finish()
        return episode.label, episode.events.get("jam_onset")


def _load(dataset: str | PathLike[str] | Dataset | None) -> tuple[Dataset, Path | None]:
    """The dataset, and its dataset cache entry when this call loaded it from a folder.

    A ``Dataset`` object gets no entry: it may have been changed since it was loaded.
    """
    if isinstance(dataset, Dataset):
        return dataset, None
    from collar_gym.data import dataset_cache_entry
    from collar_gym.sources import resolve_dataset

    data = resolve_dataset(dataset)
    if data.root is None:
        return data, None
    # the entry of the folder's content as resolve_dataset loaded it (default options)
    entry = dataset_cache_entry(data.root)
    return data, entry if entry is not None and entry.is_dir() else None


def _split_positions(dataset: Dataset, name: str) -> np.ndarray:
    """Positions of one part of the dataset's fixed split, or an error saying why there is none."""
    where = f" at {dataset.root}" if dataset.root else ""
    check_split(name)
    if len(dataset) == 0:
        raise ValueError(f"the dataset{where} has no episodes")
    if name == "all":
        return np.arange(len(dataset))
    try:
        train, test = dataset.split_indices()
    except ValueError as error:
        raise ValueError(
            f"cannot take the {name!r} split of the dataset{where} ({len(dataset)} episodes, "
            f"{dataset.class_counts()}): {error}"
        ) from error
    positions = train if name == "train" else test
    if len(positions) == 0:
        raise ValueError(f"the {name!r} split of the dataset{where} has no episodes")
    return positions


def _no_episode(choice: Any, dataset: Dataset) -> int:
    raise ValueError(
        f"options['episode']={choice!r}: expected an integer position in [0, {len(dataset)}), "
        "an episode id of the split, or None for the next episode"
    )


def _action_index(action: Any) -> int:
    """The action as a Python int in [0, 4), or a clear error."""
    if isinstance(action, (int, np.integer)) or (
        isinstance(action, np.ndarray) and action.shape == () and action.dtype.kind in "iu"
    ):
        index = int(action)
        if 0 <= index < N_ACTIONS:
            return index
    raise ValueError(
        f"invalid action {action!r}: expected an integer in [0, {N_ACTIONS}): "
        + ", ".join(f"{i} {name}" for i, name in enumerate(ACTIONS))
    )
