"""The ``CollarScrewLine-v0`` environment: the task's economics at the level of a pin."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from collar_gym.costs import DEFAULT_LINE_COSTS, MOUNTED, LineCosts
from collar_gym.data import CLASSES, Episode
from collar_gym.data.value_checks import real_number
from collar_gym.envs.actions import N_ACTIONS, WAIT, action_index
from collar_gym.envs.collar_screw import (
    RESET_OPTIONS,
    CollarScrewEnv,
    Observation,
    check_reset_options,
)

#: The cost terms of ``info`` (every step; zero but on the step that ends an attempt,
#: except ``cost_time``, which is charged as time passes).
LINE_COST_TERMS: tuple[str, ...] = (
    "cost_time", "cost_collar", "cost_abort", "cost_defect", "cost_damage", "cost_rework",
)  # fmt: skip
_NO_COSTS = dict.fromkeys(LINE_COST_TERMS, 0.0)


def retry_plan(
    ids: Sequence[str], seed: int, max_aborts: int = DEFAULT_LINE_COSTS.max_aborts
) -> list[list[str]]:
    """Fixed retry attempts for paired evaluations: pin ``i`` starts with ``ids[i]`` and
    retries with ``max_aborts - 1`` attempts drawn uniformly from ``ids`` (seeded).

    Passed as ``reset(options={"episode": ids[i], "retries": plan[i]})`` every policy
    meets the same attempts on the same pin.

    :param ids: the episode ids of the split, one pin each.
    :param seed: seeds the draws.
    :param max_aborts: the line's ``max_aborts`` (:class:`~collar_gym.costs.LineCosts`).
    :return: one list of ``max_aborts - 1`` ids per pin.
    """
    rng = np.random.default_rng(seed)
    draws = rng.integers(0, len(ids), size=(len(ids), max_aborts - 1))
    return [[ids[j] for j in row] for row in draws]


class CollarScrewLineEnv(gym.Env[Observation, int]):
    """
    ## Description
    The pin-level form of :class:`~collar_gym.envs.collar_screw.CollarScrewEnv`: one
    episode is one pin of the structure, which needs a collar. The robot makes an
    attempt, streamed as in ``CollarScrew-v0``; the agent watches it and may *accept* it
    (verdict "mounted": the screwing program runs to its end and the robot moves to the
    next pin) or *abort* it (verdict "not mounted": back the collar off; "jammed": the jam
    procedure, cut the collar off and inspect the pin). An abort is followed by a fresh
    attempt on the same pin: another recorded attempt drawn from the split (replay) or a
    new simulated one (sim). The episode ends when an attempt is accepted, or after
    ``max_aborts`` aborted attempts, when an operator mounts the collar by hand (manual
    rework). Aborting everything therefore never finishes the job: the pin always goes to
    manual rework, by construction.

    The costs are those of :class:`~collar_gym.costs.LineCosts` (one model with the
    single-attempt matrix of ``CollarScrew-v0``, which is derived from the same constants).

    ## Action Space
    ``Discrete(4)``, as ``CollarScrew-v0`` (:mod:`collar_gym.envs.actions`): 0 wait, 1
    accept ("mounted"), 2 abort as "not mounted", 3 abort as "jammed". :meth:`action_masks`
    (the method sb3-contrib's ``MaskablePPO`` reads) allows verdicts only from the first
    contact of the attempt on (its ``first_contact`` event, else the contact its forces show,
    :func:`~collar_gym.preprocessing.contact_time`): before it, nothing tells a good attempt
    from a bad one.

    ## Observation Space
    ``Dict`` of three entries:

    | Key       | Space                                | Content |
    |-----------|--------------------------------------|---------|
    | "signals" | ``Box(-F, F, (window, C), float32)`` | the current attempt's last ``window`` normalised samples, as ``CollarScrew-v0`` |
    | "elapsed" | ``Box(0, F, (1,), float32)``         | seconds since the current attempt's first sample |
    | "attempt" | ``Box(0, max_aborts, (1,), float32)``| attempts aborted so far on this pin |

    The channels of ``signals``, their units and the sensor site they are measured at
    (``ft_site`` in the simulator) are those of ``CollarScrew-v0``'s channel table
    (:class:`~collar_gym.envs.collar_screw.CollarScrewEnv`), normalised with the same
    training-split statistics (:attr:`mean`, :attr:`std`).

    ## Rewards
    The reward is minus the cost, in the terms of :data:`LINE_COST_TERMS`, all in ``info``:

    - *cost_time*: ``time_cost`` per second of an attempt, charged as the stream advances;
      an accepted attempt runs to its end, so accepting charges the rest of the recording;
    - *cost_collar*: ``collar_cost`` for every attempt, on the step that ends it;
    - *cost_abort*: the abort procedure's cost on the true outcome (backing a seated
      collar off, the wrong recovery on a jam, the jam procedure);
    - *cost_defect*: an accepted failed mount (``accepted_failure_cost``) or jam
      (``accepted_jam_cost``);
    - *cost_damage*: ``damage_cost`` per second screwed past a jam's onset, up to the abort
      or to the end of an accepted attempt, charged on the step that ends the attempt;
    - *cost_rework*: ``manual_rework_cost`` when the ``max_aborts``-th attempt is aborted.

    An attempt's terms are :meth:`LineCosts.attempt_cost
    <collar_gym.costs.LineCosts.attempt_cost>`'s; a pin's return is minus their sum over its
    attempts, plus the rework. ``reward_scale`` multiplies every reward (and not ``info``).
    The constants' defaults are :data:`~collar_gym.costs.DEFAULT_LINE_COSTS`'s (the README
    tabulates them).

    ## Starting State
    As ``CollarScrew-v0``; ``reset(options={"episode": i_or_id, "retries": [ids]})`` picks
    the pin's first recorded attempt and the attempts that follow aborts (replay; when the
    list runs out, or without it, they come from the environment's own order;
    :func:`retry_plan` draws such lists); any other option key is refused. ``reset``'s
    ``info`` is ``CollarScrew-v0``'s with ``attempt`` 0.

    ## Episode End
    ### Termination
    Terminates when an attempt is accepted (also by waiting past its last sample: the
    robot finished, ``info["committed"]`` False) or when the ``max_aborts``-th attempt is
    aborted. Every step's ``info`` holds the cost terms, ``attempt``, ``attempt_ended``,
    ``phase``, ``episode_id`` and ``elapsed``. The step that ends an attempt reports
    ``attempt_ended`` True and, for that attempt, ``outcome``, ``verdict``,
    ``decision_time``, ``committed`` and ``attempt_episode_id``; the step that ends the pin
    also ``attempts`` (a list of those per attempt, with its ``cost``) and
    ``manual_rework``. An aborted attempt's step returns the next attempt's first
    observation, and its ``episode_id``, ``phase`` and ``elapsed``.

    ### Truncation
    Never: a pin ends after at most ``max_aborts`` attempts, each bounded by its recording
    (or protocol). ``truncated`` only comes from wrappers such as ``TimeLimit``.

    ## Arguments
    ```python
    import gymnasium as gym
    env = gym.make("collar_gym:CollarScrewLine-v0", source="replay", split="train", stride=25)
    ```

    | Parameter      | Type                 | Default    | Description |
    |----------------|----------------------|------------|-------------|
    | `line_costs`   | `LineCosts` or None  | `None`     | the line's constants; None: :data:`~collar_gym.costs.DEFAULT_LINE_COSTS` |
    | `reward_scale` | float                | `1.0`      | multiplies the reward (RL often learns better with rewards of order 1) |
    | `**kwargs`     |                      |            | the attempt's: `source`, `dataset`, `split`, `channels`, `window`, `stride`, `sim_params`, `render_mode`, as ``CollarScrew-v0`` (keywords only) |

    The keywords go to the inner :class:`~collar_gym.envs.collar_screw.CollarScrewEnv`
    (:attr:`attempt_env`), the one place they are checked; its single-attempt costs
    (`costs`, `time_cost`, `damage_cost`) are refused: ``line_costs`` prices the pin (the
    attempt is built with ``line_costs.time_cost``, the rate its waits charge).

    ## Vectorized environment
    There is no native vector entry point: ``gym.make_vec("collar_gym:CollarScrewLine-v0",
    num_envs=n)`` builds Gymnasium's ``SyncVectorEnv`` (``vectorization_mode="async"``:
    ``AsyncVectorEnv``), and Stable-Baselines3 wraps copies in a ``DummyVecEnv`` (as
    :mod:`agents.rl_line` does). ``tests/test_env_line.py`` checks that the sync vector
    env gives each copy's observations, rewards and terminations as the copy alone would.

    ## Citation
    As ``CollarScrew-v0``'s: Lahr et al., *Improving Failure Prediction in Aircraft
    Fastener Assembly Using Synthetic Data in Imbalanced Datasets*, arXiv:2505.03917 (2025);
    the README's "Citing" gives the BibTeX.

    ## Version History
    * v0: Initial version. Fixed since: ``reset`` refuses option keys other than
      ``"episode"`` and ``"retries"`` (they were ignored); ``split`` is checked for
      ``source="sim"`` too; ``LineCosts`` refuses bools and non-numbers by name;
      :meth:`action_masks` and :attr:`at_end` before the first ``reset`` raise a
      ``RuntimeError`` saying so; as in ``CollarScrew-v0``, ``channels`` given as bytes is
      refused by name and a stored replay table whose statistics have another number of
      channels is rebuilt with a warning.
    """

    metadata = CollarScrewEnv.metadata

    def __init__(
        self, *, line_costs: LineCosts | None = None, reward_scale: float = 1.0, **kwargs: Any
    ) -> None:
        refused = sorted(kwargs.keys() & {"costs", "time_cost", "damage_cost"})
        if refused:
            raise TypeError(
                f"CollarScrewLineEnv takes no {', '.join(refused)}: the single-attempt costs do "
                "not apply to a pin; pass line_costs=LineCosts(...) instead"
            )
        if not (line_costs is None or isinstance(line_costs, LineCosts)):
            raise ValueError(f"line_costs={line_costs!r}: expected a LineCosts or None")
        self.line_costs = line_costs if line_costs is not None else DEFAULT_LINE_COSTS
        if not real_number(reward_scale) or reward_scale <= 0:
            raise ValueError(f"reward_scale must be a positive number, got {reward_scale!r}")
        self.reward_scale = float(reward_scale)
        # the attempt charges the line's time_cost for the seconds a wait watches
        self.attempt_env = CollarScrewEnv(time_cost=self.line_costs.time_cost, **kwargs)
        inner = self.attempt_env
        self.source, self.dataset, self.channels = inner.source, inner.dataset, inner.channels
        self.mean, self.std, self.normaliser = inner.mean, inner.std, inner.normaliser
        self.window, self.stride, self.render_mode = inner.window, inner.stride, inner.render_mode
        self.metadata = inner.metadata
        self.action_space = spaces.Discrete(N_ACTIONS)
        k = float(self.line_costs.max_aborts)
        self.observation_space = spaces.Dict(
            {
                "signals": inner.observation_space["signals"],
                "elapsed": inner.observation_space["elapsed"],
                "attempt": spaces.Box(0.0, k, (1,), np.float32),
            }
        )
        self._over = True
        self._retries: list[int] = []  # the pin's next attempts, as positions
        self._attempts: list[dict[str, Any]] = []  # the pin's ended attempts

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Observation, dict[str, Any]]:
        """Start a pin; ``options``: ``episode`` (its first attempt), ``retries`` (see above).

        :param seed: seeds the environment's RNG (passed on to the attempt's environment).
        :param options: None, or a dict of ``episode`` and ``retries``; any other key is refused.
        :raises ValueError: for an unknown option, or an attempt the split does not hold.
        """
        self._over = True  # until an attempt has started (the options may be refused)
        options = check_reset_options(options, (*RESET_OPTIONS, "retries"))
        super().reset(seed=seed)
        retries = options.pop("retries", [])
        if isinstance(retries, (str, bytes)) or not isinstance(retries, Sequence):
            raise ValueError(
                f"options['retries']={retries!r}: expected a list of recorded attempts (ids or "
                "positions of the split)"
            )
        # positions, resolved now: a bad one is refused here, not at the abort that plays it
        self._retries = [self.attempt_env.episode_position(c, "retries") for c in retries]
        obs, info = self.attempt_env.reset(seed=seed, options=options or None)
        self._over, self._attempts = False, []
        return self._observation(obs, 0), info | {"attempt": 0}

    def step(
        self, action: int | np.integer
    ) -> tuple[Observation, float, bool, bool, dict[str, Any]]:
        if self._over:
            raise RuntimeError(
                "no pin is being worked on (it ended with an accepted attempt or manual rework, "
                "or reset() was never called): call reset() first"
            )
        if action.__class__ is not int or not 0 <= action < N_ACTIONS:  # fast path: a plain int
            action = action_index(action)
        inner, costs = self.attempt_env, self.line_costs
        if action == WAIT and not inner.at_end:
            obs, _, _, _, step = inner.step(WAIT)
            aborts = len(self._attempts)  # = self.aborts while the pin runs: an accept ends it
            info = {"phase": step["phase"], "episode_id": step["episode_id"],
                    "elapsed": step["elapsed"], "attempt_ended": False,
                    **_NO_COSTS, "cost_time": step["cost_time"], "attempt": aborts}  # fmt: skip
            reward = -self.reward_scale * step["cost_time"]
            return self._observation(obs, aborts), reward, False, False, info
        obs, _, _, _, step = inner.step(action)
        episode = inner.played_episode()
        verdict = CLASSES.index(step["verdict"])
        attempt = costs.attempt_cost(
            episode.label, verdict, float(step["decision_time"]), episode.duration,
            episode.since_start("jam_onset"),
        )  # fmt: skip
        record = {
            "attempt_episode_id": episode.id,
            "outcome": step["outcome"],
            "verdict": step["verdict"],
            "decision_time": step["decision_time"],
            "committed": step["committed"],
        }
        self._attempts.append(record | {"cost": sum(attempt.values())})
        # the waits charged the seconds watched up to the decision
        terms = attempt | {"cost_time": attempt["cost_time"] - costs.time_cost * step["elapsed"]}
        info = {k: v for k, v in step.items() if not k.startswith("cost_")} | record
        info["attempt_ended"] = True
        aborted = verdict != MOUNTED
        rework = aborted and len(self._attempts) >= costs.max_aborts
        terms["cost_rework"] = costs.manual_rework_cost if rework else 0.0
        if not aborted or rework:
            self._over = True
            info |= {"attempts": list(self._attempts), "manual_rework": rework}
        else:
            options = {"episode": self._retries.pop(0)} if self._retries else None
            obs, fresh = inner.reset(options=options)
            info |= fresh
        aborts = self.aborts
        info |= terms | {"attempt": aborts}
        reward = -self.reward_scale * sum(terms.values())
        return self._observation(obs, aborts), reward, self._over, False, info

    def action_masks(self) -> np.ndarray:
        """(4,) bools: waiting always, verdicts only from the attempt's first contact on.

        :raises RuntimeError: before the first ``reset``.
        """
        self.attempt_env.require_episode("action_masks()")
        contact = self.attempt_env.in_contact
        return np.array([True, contact, contact, contact])

    def render(self) -> np.ndarray | None:
        return self.attempt_env.render()

    def close(self) -> None:
        self.attempt_env.close()

    @property
    def period(self) -> float:
        """Seconds between two samples of the streamed attempts."""
        return self.attempt_env.period

    @property
    def at_end(self) -> bool:
        """Whether the latest observation shows the current attempt's last sample."""
        return self.attempt_env.at_end

    @property
    def episode(self) -> Episode | None:
        """The recorded attempt being replayed now (None for the live source)."""
        return self.attempt_env.episode

    @property
    def aborts(self) -> int:
        """Attempts aborted so far on this pin."""
        return sum(a["verdict"] != CLASSES[MOUNTED] for a in self._attempts)

    @staticmethod
    def _observation(obs: Observation, aborts: int) -> Observation:
        return obs | {"attempt": np.array([aborts], dtype=np.float32)}
