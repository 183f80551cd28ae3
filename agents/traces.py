"""Belief traces: a classifier's probabilities at every decision point of episodes.

Calibration, the cost-aware policy's waiting cost and the choice of a threshold are all
fitted on traces of validation episodes; :func:`record_traces` records them through
the environment, so they hold exactly the probabilities the policies will see.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from agents.common.belief import Belief
from agents.common.env_access import current_episode, episode_ids
from agents.common.policies import WAIT, VerdictPolicy
from agents.common.stream import StreamState


@dataclass(frozen=True)
class BeliefTrace:
    """One episode's uncalibrated probabilities at each step.

    :param episode_id: the episode.
    :param label: its true class index.
    :param times: (K,) seconds from the first sample to the newest at each step.
    :param proba: (K, 3) the scorer's probabilities at each step.
    :param duration: seconds of the recording.
    :param onset: the jam's onset, seconds from the first sample (as ``times``), when known.
    :param ready: (K,) whether the belief rested on evidence at each step (None: always).
    """

    episode_id: str
    label: int
    times: np.ndarray
    proba: np.ndarray
    duration: float
    onset: float | None = None
    ready: np.ndarray | None = None


class _Recorder(VerdictPolicy):
    """Always waits, and keeps the belief of every step in its state."""

    name = "recorder"

    def __init__(self, belief: Belief, env) -> None:
        self.belief = belief
        super().__init__(env)

    def act(self, state: StreamState, new_rows: np.ndarray, elapsed: float, index: int) -> int:
        trace = state.memory.setdefault("trace", [])
        trace.append((elapsed, self.belief.raw(state), self.belief.ready(state)))
        return WAIT


def record_traces(
    env,
    belief: Belief,
    episodes: Sequence[str] | None = None,
    progress: Callable[[str], None] | None = None,
) -> list[BeliefTrace]:
    """Play episodes to their end and record the belief at each step.

    :param env: a ``CollarScrew-v0`` environment (replay source).
    :param belief: the classifier's belief (its cache fills as a side effect).
    :param episodes: episode ids to play (default: every episode of the environment's split).
    :param progress: receives a line at each sixth of the episodes (None: silent); scoring
        every step of a recording takes seconds an episode.
    """
    recorder = _Recorder(belief, env)
    traces = []
    ids = episode_ids(env) if episodes is None else list(episodes)
    every, started = max(1, -(-len(ids) // 6)), time.perf_counter()
    for done_count, episode_id in enumerate(ids, start=1):
        obs, _ = env.reset(options={"episode": episode_id})
        state, done = None, False
        while not done:
            _, state = recorder.predict(obs, state, episode_start=np.array([state is None]))
            obs, _, terminated, truncated, _ = env.step(WAIT)
            done = terminated or truncated
        episode = current_episode(env)
        times, proba, ready = zip(*state[0].memory["trace"], strict=True)
        traces.append(
            BeliefTrace(
                episode_id=episode.id,
                label=episode.label,
                times=np.asarray(times),
                proba=np.asarray(proba),
                duration=episode.duration,
                onset=episode.since_start("jam_onset"),
                ready=np.asarray(ready),
            )
        )
        if progress is not None and (done_count % every == 0 or done_count == len(ids)):
            progress(
                f"  beliefs recorded on {done_count}/{len(ids)} episodes "
                f"({time.perf_counter() - started:.0f} s)"
            )
    return traces
