"""A new user's PPO: Stable-Baselines3's PPO with its defaults and ``MultiInputPolicy``,
straight on ``CollarScrewLine-v0``, trained and scored as the README's example does it.

No belief, no masks, no wrapper: the agent sees the environment's own observation (the
window of normalised F/T samples, the elapsed time, the attempts aborted) and acts on its
four actions. :func:`train_and_score` trains one seed on a dataset's training split and
plays every pin of its test split once, each reset seeded as the example seeds it, so the
same model meets the same retries every time. The benchmark runs it and its report decides
the issue's target from the numbers (:func:`agents.report_benchmark.targets`): the first
verdicts of the pins, whether they are one verdict for all, and whether the agent costs less
than accepting every attempt on the same pins.
"""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from classifiers.placement import torch_threads
from collar_gym.costs import MOUNTED
from collar_gym.data import CLASSES, Dataset
from collar_gym.envs.actions import verdict_action

#: The README example's settings: samples per wait, and PPO's environment steps.
STRIDE = 25
TIMESTEPS = 30_000
#: The action accepting an attempt ("mounted").
ACCEPT = verdict_action(MOUNTED)


def _play(
    test: gym.Env, act: Callable[[dict], int]
) -> tuple[list[str], list[str], list[float], list[float]]:
    """Every pin of ``test`` once (pin ``i`` starts with episode ``i``, reset seeded with
    ``i``): the first attempts' outcomes, verdicts and decision times, and each pin's cost."""
    outcomes, verdicts, times, costs = [], [], [], []
    for i in range(len(test.unwrapped.dataset)):
        obs, _ = test.reset(seed=i, options={"episode": i})
        done, cost, first = False, 0.0, None
        while not done:
            obs, reward, done, _, info = test.step(act(obs))
            cost -= reward
            if first is None and info["attempt_ended"]:
                first = (info["outcome"], info["verdict"], float(info["decision_time"]))
        outcomes.append(first[0])
        verdicts.append(first[1])
        times.append(first[2])
        costs.append(cost)
    return outcomes, verdicts, times, costs


def train_and_score(
    dataset: Dataset,
    seed: int,
    timesteps: int = TIMESTEPS,
    stride: int = STRIDE,
    out: str | Path | None = None,
) -> dict[str, Any]:
    """Train SB3's default PPO on ``dataset``'s training split, then play its test split.

    :param dataset: the dataset (its fixed train/test split).
    :param seed: PPO's seed.
    :param timesteps: PPO's environment steps.
    :param stride: samples a wait advances.
    :param out: where SB3 logs and the model (``model.zip``) go (None: SB3's own default).
    :return: ``seed``, ``timesteps``, ``stride``, ``train_seconds``, ``n_pins``, ``mean_cost`` and
        ``always_mounted_cost`` (per pin, on the same pins), ``first_verdicts`` (class:
        count), ``first_verdicts_by_outcome`` (outcome: {verdict: count}),
        ``median_first_decision_s``, ``one_verdict`` (the class every first attempt got,
        else None) and ``pays`` (cheaper than accepting every attempt).
    """
    from stable_baselines3 import PPO
    from stable_baselines3.common.logger import configure

    env = gym.make("collar_gym:CollarScrewLine-v0", dataset=dataset, stride=stride)
    model = PPO("MultiInputPolicy", env, seed=seed)
    if out is not None:
        out = Path(out)
        model.set_logger(configure(str(out), [""]))  # no log output; no folder in /tmp
    t0 = time.perf_counter()
    with torch_threads(1):  # the small default networks: one thread is faster
        model.learn(timesteps)
    train_seconds = time.perf_counter() - t0
    if out is not None:
        model.save(out / "model.zip")
    env.close()

    test = gym.make("collar_gym:CollarScrewLine-v0", dataset=dataset, split="test", stride=stride)
    outcomes, verdicts, times, costs = _play(
        test, lambda obs: int(model.predict(obs, deterministic=True)[0])
    )
    accepted = _play(test, lambda obs: ACCEPT)[3]
    test.close()
    counts = Counter(verdicts)
    by_outcome = {o: dict(Counter(v for oo, v in zip(outcomes, verdicts, strict=True) if oo == o))
                  for o in CLASSES if o in outcomes}  # fmt: skip
    mean_cost, accept_cost = float(np.mean(costs)), float(np.mean(accepted))
    return {
        "seed": seed,
        "timesteps": timesteps,
        "stride": stride,
        "train_seconds": round(train_seconds, 1),
        "n_pins": len(costs),
        "mean_cost": mean_cost,
        "always_mounted_cost": accept_cost,
        "first_verdicts": {c: counts.get(c, 0) for c in CLASSES},
        "first_verdicts_by_outcome": by_outcome,
        "median_first_decision_s": float(np.median(times)),
        "one_verdict": verdicts[0] if len(counts) == 1 else None,
        "pays": mean_cost < accept_cost - 1e-9,
    }


__all__ = ["STRIDE", "TIMESTEPS", "train_and_score"]
