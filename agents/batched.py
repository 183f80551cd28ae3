"""Batched evaluation: many environments, one decision call for all of them per step.

:func:`run_pins` plays a queue of pins over a list of ``CollarScrewLine-v0`` environments
(wrapped as the acting policy needs): at every step the observations of all busy
environments are stacked and ``act`` is called once (one forward pass of a network for
all of them); when an environment finishes its pin it takes the next one. Each pin is
started with ``reset(options={"episode": id, "retries": [...]})``, so a policy meets the
same attempts as every other policy.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from agents.common.belief import apply_temperature
from agents.stopping import WAIT, PinPlay, Rule
from classifiers.placement import torch_threads
from classifiers.stream_features import BlockStream
from classifiers.streaming import StreamingBeliefModel
from collar_gym.data import CLASSES
from collar_gym.envs.actions import WAIT as WAIT_ACTION
from collar_gym.envs.actions import verdict_action


def run_pins(
    envs: Sequence,
    pins: Sequence[tuple[str, Sequence[str]]],
    act: Callable[[np.ndarray, np.ndarray], np.ndarray] | BatchActor,
    threads: int = 1,
) -> tuple[list[dict], PinPlay]:
    """Play every pin once; return each pin's first-attempt decision and what the pins gave.

    :param envs: environments (``CollarScrewLine-v0``, possibly wrapped, reward scale 1).
    :param pins: ``(first attempt id, retry ids)`` per pin.
    :param act: ``(stacked observations (m, ...), masks (m, 4)) -> actions (m,)`` for the
        m busy environments (in index order), or a :class:`BatchActor`.
    :param threads: torch threads while playing: one, since each step's forward is of at
        most ``len(envs)`` rows (:func:`~classifiers.placement.torch_threads`).
    :return: per pin, a list of its attempts' ``{"episode", "step", "verdict", "time"}`` in
        the order played, and the pins' costs, attempts and manual rework as played.
    """
    if isinstance(act, BatchActor):
        act.start(len(envs))
    queue = list(range(len(pins)))[::-1]
    # plain lists: a numpy item read and write per step costs more than the step's arithmetic
    costs = [0.0] * len(pins)
    attempts = [0] * len(pins)
    rework = [False] * len(pins)
    decided: list[list[dict]] = [[] for _ in pins]
    busy: dict[int, dict] = {}  # env index -> the pin it works on
    obs: dict[int, np.ndarray] = {}
    fresh = np.zeros(len(envs), bool)  # a new attempt starts at this observation

    def start(e: int) -> None:
        if not queue:
            return
        p = queue.pop()
        episode, retries = pins[p]
        obs[e], _ = envs[e].reset(options={"episode": episode, "retries": list(retries)})
        busy[e] = {"pin": p, "k": 0}
        fresh[e] = True

    for e in range(len(envs)):
        start(e)
    bare = [env.unwrapped for env in envs]
    with torch_threads(threads):
        while busy:
            order = sorted(busy)
            masks = np.array([envs[e].action_masks() for e in order])  # faster than np.stack
            if isinstance(act, BatchActor):
                ends = np.array([bare[e].at_end for e in order])
                actions = act(np.array(order), [obs[e] for e in order], masks, fresh[order], ends)
            else:
                actions = np.asarray(act(np.stack([obs[e] for e in order]), masks)).reshape(-1)
            fresh[:] = False
            for e, a in zip(order, np.asarray(actions).tolist(), strict=True):
                state = busy[e]
                obs[e], reward, done, truncated, info = envs[e].step(int(a))
                ended = info["attempt_ended"]
                fresh[e] = ended
                costs[state["pin"]] -= reward
                attempts[state["pin"]] += ended
                if ended:
                    decided[state["pin"]].append({
                        "episode": info["attempt_episode_id"],
                        "step": info.get("belief_step", state["k"]),  # agents may repeat a wait
                        "verdict": CLASSES.index(info["verdict"]),
                        "time": info["decision_time"],
                    })  # fmt: skip
                state["k"] = 0 if ended else state["k"] + 1
                if done or truncated:
                    rework[state["pin"]] = info.get("manual_rework", False)
                    del busy[e]
                    start(e)
    return decided, PinPlay(
        costs=np.array(costs), attempts=np.array(attempts, np.int64), manual_rework=np.array(rework)
    )


class BatchActor:
    """A policy acting on many environments at once, with per-environment state."""

    def start(self, n_envs: int) -> None:
        """Allocate the state of ``n_envs`` environments."""

    def __call__(
        self, envs: np.ndarray, observations: list, masks: np.ndarray, fresh: np.ndarray,
        ends: np.ndarray,
    ) -> np.ndarray:  # fmt: skip
        """Actions of the busy environments ``envs``: their observations, masks, whether each
        observation starts a new attempt, and whether it shows the recording's last sample
        (on the line the robot knows when its screwing program ends)."""
        raise NotImplementedError


class StreamingRuleActor(BatchActor):
    """A stopping rule on the streaming belief, computed online from the observations.

    Every environment's new raw samples are recovered from its normalised window (the
    elapsed time tells how many are new); each environment keeps the samples of its block
    still filling (:class:`~classifiers.stream_features.BlockStream`) and its filters'
    state, and the MLP scores every block completed at this step in **one** forward pass
    for all environments. At an attempt's last sample the belief is the model's end head's
    verdict on the complete recording, if it has one. Where the windows give back the
    recording's samples, the beliefs are :func:`~agents.trace_arrays.trace_arrays`' to the
    bit, whatever the number of environments (tested).

    :param model: the streaming belief model.
    :param temperature: calibration temperature; ``bias``: its class logit offsets.
    :param rule: the stopping rule (its state sized to all environments).
    :param mean: (C,) the environments' normalisation mean; ``std``: its scale.
    :param period: seconds between samples.
    """

    def __init__(self, model: StreamingBeliefModel, temperature: float, bias, rule: Rule,
                 mean: np.ndarray, std: np.ndarray, period: float) -> None:  # fmt: skip
        self.model, self.rule = model, rule
        self.temperature, self.bias = temperature, None if bias is None else np.asarray(bias)
        self.mean, self.std, self.period = (
            np.asarray(mean, np.float64),
            np.asarray(std, np.float64),
            period,
        )
        c = len(model.channels)
        if self.mean.shape != (c,) or self.std.shape != (c,):
            raise ValueError(
                f"the environments' mean and std have shapes {self.mean.shape} and "
                f"{self.std.shape}: the model reads {c} channels, {list(model.channels)}; "
                "build the environments with channels=model.channels"
            )

    def start(self, n_envs: int) -> None:
        self.bank = self.model.bank(n_envs)
        self.blocks = BlockStream(n_envs, len(self.model.channels))
        self.seen = np.zeros(n_envs, np.int64)
        self.steps = np.zeros(n_envs, np.int64)
        self.proba = np.tile(self.model.prior, (n_envs, 1))
        self.cal = apply_temperature(self.proba, self.temperature, self.bias)
        self.last = np.zeros((n_envs, self.bank.width))  # the bank's outputs of the last block
        self.rule.reset(n_envs)

    def __call__(self, envs, observations, masks, fresh, ends):
        n_all = len(self.seen)
        if fresh.any():
            new = envs[fresh]
            self.bank.reset(new)
            self.blocks.reset(new)
            self.seen[new] = 0
            self.steps[new] = 0
            self.proba[new] = self.model.prior
            self.cal[new] = apply_temperature(self.proba[new], self.temperature, self.bias)
            cleared = np.zeros(n_all, bool)
            cleared[new] = True
            self.rule.clear(cleared)
        elapsed = np.concatenate([o["elapsed"] for o in observations]).astype(np.float64)
        n_now = np.rint(elapsed / self.period).astype(np.int64) + 1
        n_new = n_now - self.seen[envs]
        window = int(n_new.max())  # the windows' last samples, which hold every new one
        if window > len(observations[0]["signals"]):
            raise ValueError(
                f"{window} new samples but the window shows {len(observations[0]['signals'])}: "
                "the environments' stride must not exceed their window"
            )
        signals = np.array([o["signals"][len(o["signals"]) - window :] for o in observations])
        self.seen[envs] = n_now
        # the recording's float32 samples back, as agents.common.stream.StreamState does
        values = (signals * self.std + self.mean).astype(np.float32)
        for rows, features in self.blocks.add(values, n_new, envs):
            bank = self.bank.push(features, rows)
            # one forward for every environment with a new block
            self.proba[rows] = self.model.forward(self.model.normalise(bank))
            self.cal[rows] = apply_temperature(self.proba[rows], self.temperature, self.bias)
            self.last[rows] = bank
        if self.model.end_head is not None and ends.any():
            rows = envs[ends]
            end = self.model.proba_end(self.last[rows], self.bank.k[rows] > 0)
            self.proba[rows], self.cal[rows] = end, end
        t = np.zeros(n_all)
        ready = np.zeros(n_all, bool)
        at_end = np.zeros(n_all, bool)
        t[envs] = elapsed
        ready[envs] = masks[:, 1]
        at_end[envs] = ends
        out = self.rule.step(self.steps, self.proba, self.cal, t, ready, at_end)
        self.steps[envs] += 1
        return np.where(out[envs] == WAIT, WAIT_ACTION, verdict_action(out[envs]))
