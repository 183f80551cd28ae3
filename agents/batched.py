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


def run_pins(
    envs: Sequence,
    pins: Sequence[tuple[str, Sequence[str]]],
    act: Callable[[np.ndarray, np.ndarray], np.ndarray],
) -> tuple[list[dict], np.ndarray]:
    """Play every pin once; return each pin's first-attempt decision and its cost.

    :param envs: environments (``CollarScrewLine-v0``, possibly wrapped, reward scale 1).
    :param pins: ``(first attempt id, retry ids)`` per pin.
    :param act: ``(observations (n, ...), masks (n, 4)) -> actions (n,)``.
    :return: per pin ``{"step", "verdict", "time"}`` of its first attempt, and (n_pins,) costs.
    """
    queue = list(range(len(pins)))[::-1]
    costs = np.zeros(len(pins))
    first: list[dict] = [{} for _ in pins]
    busy: dict[int, dict] = {}  # env index -> the pin it works on
    obs: dict[int, np.ndarray] = {}

    def start(e: int) -> None:
        if not queue:
            return
        p = queue.pop()
        episode, retries = pins[p]
        obs[e], _ = envs[e].reset(options={"episode": episode, "retries": list(retries)})
        busy[e] = {"pin": p, "k": 0, "first": True}

    for e in range(len(envs)):
        start(e)
    while busy:
        order = sorted(busy)
        batch = np.stack([obs[e] for e in order])
        masks = np.stack([envs[e].action_masks() for e in order])
        actions = np.asarray(act(batch, masks)).reshape(-1)
        for e, a in zip(order, actions.tolist(), strict=True):
            state = busy[e]
            obs[e], reward, done, truncated, info = envs[e].step(int(a))
            costs[state["pin"]] -= reward
            if state["first"] and info["attempt_ended"]:
                first[state["pin"]] = {
                    "step": state["k"], "verdict": ("mounted", "not_mounted", "jammed").index(info["verdict"]),
                    "time": info["decision_time"],
                }  # fmt: skip
                state["first"] = False
            state["k"] += 1
            if done or truncated:
                del busy[e]
                start(e)
    return first, costs
