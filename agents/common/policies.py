"""The policy interface every agent implements: Stable-Baselines3's ``predict``.

``predict(observation, state, episode_start, deterministic) -> (actions, state)``
takes one ``CollarScrew-v0`` observation (a dict of ``signals`` (window, C) and
``elapsed`` (1,)) or a batch of them from a vectorised environment (a leading batch
axis on both), as SB3's ``BasePolicy.predict`` does, so the same loop (or SB3's
``evaluate_policy``) runs a learned model and a hand-written rule alike. ``state`` is a
list with one :class:`~agents.common.stream.StreamState` per environment: the raw stream
seen so far and the policy's memory; ``episode_start`` (one bool per environment, as a
VecEnv reports it) clears an environment's state.

Actions follow the environment: 0 wait, 1 + c commits class ``c`` (1 mounted,
2 not mounted, 3 jammed).
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from agents.common.stream import StreamSpec, StreamState
from collar_gym.envs.actions import WAIT, verdict_action  # noqa: F401  (the policies' names)


class VerdictPolicy(ABC):
    """A deterministic policy over ``CollarScrew-v0`` observations: wait, or commit a verdict.

    Not SB3's ``BasePolicy`` (a torch module that samples actions unless told to be
    deterministic): it only borrows ``predict``'s signature, and every policy here decides
    deterministically, so ``deterministic`` defaults to True.

    :param env: the environment (or VecEnv) it acts on; policies that rebuild the raw
        stream read its normalisation, those that need ground truth (the oracle) or the
        end of the recording (the full-length baseline) read its current episode. Bind
        another one later with :meth:`bind`.
    """

    #: The policy's name in results and figures.
    name: str = "policy"
    #: Whether the policy rebuilds the raw stream (needs the environment's normalisation).
    needs_stream: bool = True

    def __init__(self, env=None) -> None:
        self.env = None
        self.spec: StreamSpec | None = None
        if env is not None:
            self.bind(env)

    def bind(self, env) -> VerdictPolicy:
        """Act on ``env`` from now on (its normalisation, its episodes)."""
        self.env = env
        self.spec = StreamSpec.from_env(env) if self.needs_stream else None
        belief = getattr(self, "belief", None)
        if self.spec is not None and belief is not None:
            belief.check_channels(self.spec.channels)
        return self

    def predict(
        self,
        observation: dict[str, np.ndarray],
        state: list[StreamState] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray | int, list[StreamState]]:
        """Actions for one observation or a batch of them (SB3's signature).

        :param observation: ``{"signals": (window, C) or (n, window, C), "elapsed": (1,) or (n, 1)}``.
        :param state: the previous call's state, or None at the start.
        :param episode_start: (n,) bools; True clears that environment's state.
        :param deterministic: accepted for SB3 compatibility; every policy here is deterministic.
        :return: an int for a single observation or an (n,) int array for a batch, and the new state.
        """
        signals = np.asarray(observation["signals"])
        elapsed = np.asarray(observation["elapsed"], dtype=np.float64)
        single = signals.ndim == 2
        if single:
            signals, elapsed = signals[None], elapsed.reshape(1, -1)
        n = len(signals)
        if state is None or len(state) != n:
            state = [StreamState() for _ in range(n)]
        if episode_start is not None:
            for i, start in enumerate(np.asarray(episode_start, dtype=bool).reshape(-1)):
                if start:
                    state[i] = StreamState()
        actions = np.empty(n, dtype=np.int64)
        for i in range(n):
            t = float(elapsed[i].reshape(-1)[0])
            new_rows = (
                state[i].update(self.spec, signals[i], t) if self.needs_stream else signals[i]
            )
            actions[i] = self.act(state[i], new_rows, t, i)
        return (int(actions[0]) if single else actions), state

    @abstractmethod
    def act(self, state: StreamState, new_rows: np.ndarray, elapsed: float, index: int) -> int:
        """The action of environment ``index`` at this step.

        :param state: its stream and memory (already updated with this step's rows).
        :param new_rows: the raw rows new at this step.
        :param elapsed: seconds of the newest sample.
        :param index: the environment's index in the batch (for env access).
        """
