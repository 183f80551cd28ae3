"""Evaluation speed: batched (one forward pass for all environments per step) against the
present one-episode-at-a-time path, in the same run.

On the same episodes, with the same streaming belief model and threshold rule:

1. **one at a time** (the present path, :func:`agents.evaluation.run_policy`): one
   ``CollarScrew-v0``, a :class:`~agents.policies.ThresholdPolicy` on a
   :class:`~agents.common.belief.Belief` over the model's :class:`StreamingScorer`, each
   episode played to its decision;
2. **batched online** (:func:`agents.batched.run_pins` with a
   :class:`~agents.batched.StreamingRuleActor`): ``--envs`` ``CollarScrewLine-v0``
   environments, their new blocks scored in one forward pass per step, every pin played
   with its retries;
3. **batched traces** (what the benchmark does, :mod:`agents.stopping`): the model's batch
   forward over every episode, then every rule vectorised over the episodes.

The three paths take turns, ``--repeats`` times (the shared machine's speed drifts by tens
of percent within minutes). Prints each repeat's rates, then the medians (and ranges) of
episodes per second of each path, of the ratios to the first taken within each repeat, and
of the seconds every policy of the benchmark would take on 1000 episodes along each path
(goal: 5 minutes).

Run: ``python benchmarks/bench_eval.py [--episodes 1000] [--inputs ft+kin] [--envs 64]
[--repeats 3] [--data DIR] [--episodes-from DIR]`` (default: the default dataset's training split
trains the model; the benchmark's fresh simulated set, generated and cached on first use, is
evaluated).
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np
from arguments import at_least  # beside this script

from agents.batched import StreamingRuleActor, run_pins
from agents.common.belief import Belief
from agents.evaluation import run_policy
from agents.policies import ThresholdPolicy
from agents.stopping import Formulation, Threshold, decide, decision_times
from agents.trace_arrays import STRIDE, trace_arrays
from classifiers.streaming import INPUTS, train_model
from collar_gym.data import Dataset
from collar_gym.envs import CollarScrewLineEnv, retry_plan


def main() -> None:
    parser = argparse.ArgumentParser(description=" ".join(__doc__.split("\n\n")[0].split()))
    parser.add_argument("--episodes", type=at_least(1), default=1000)
    parser.add_argument(
        "--inputs",
        choices=sorted(INPUTS),
        default="ft+kin",
        help="the belief's inputs, with their default settings",
    )
    parser.add_argument("--envs", type=at_least(1), default=64)
    parser.add_argument("--repeats", type=at_least(1), default=3,
                        help="timings of every path, taking turns (the machine's speed drifts)")  # fmt: skip
    parser.add_argument("--one-at-a-time", type=at_least(1), default=100,
                        help="episodes timed on the one-at-a-time path (it is slow)")  # fmt: skip
    parser.add_argument("--data", help="dataset folder whose training split trains the model "
                        "(default: the default dataset)")  # fmt: skip
    parser.add_argument("--episodes-from", help="dataset folder of the evaluated episodes "
                        "(default: the benchmark's cached fresh simulated set)")  # fmt: skip
    args = parser.parse_args()

    from agents.benchmark import FRESH_EPISODES, FRESH_SEED
    from collar_gym.data import load_dataset
    from collar_gym.simulation.dataset import cached_dataset
    from collar_gym.sources import resolve_dataset

    dataset = resolve_dataset(args.data)
    train, _ = dataset.train_test_split()
    fresh = (
        load_dataset(args.episodes_from) if args.episodes_from
        else cached_dataset(max(args.episodes, FRESH_EPISODES), FRESH_SEED)
    )  # fmt: skip
    episodes = Dataset(list(fresh)[: args.episodes])
    print(f"{len(episodes)} episodes; {args.inputs} model trained on {len(train)}")
    model = train_model(train, args.inputs)
    formulation = Formulation("pin")
    threshold, k = 0.9, 2

    # the environments replay the evaluated episodes beside the model's own, whose
    # training split gives them their normalisation (as the benchmark's agents are played):
    # a few evaluated episodes alone may hold too few of a class for the stratified split
    replayed = Dataset(list(train) + list(episodes))
    env = gym.make(
        "CollarScrew-v0",
        dataset=replayed,
        split="all",
        stride=STRIDE,
        window=64,
        channels=model.channels,
    )
    n1 = min(args.one_at_a_time, len(episodes))
    envs = [CollarScrewLineEnv(dataset=replayed, split="all", stride=STRIDE, window=64,
                               channels=model.channels) for _ in range(args.envs)]  # fmt: skip
    plan = retry_plan(episodes.ids, 1)
    pins = [(e, plan[i]) for i, e in enumerate(episodes.ids)]
    actor = StreamingRuleActor(model, 1.0, None, Threshold(formulation, threshold, k),
                               envs[0].mean, envs[0].std, envs[0].period)  # fmt: skip
    n_policies = 10
    per_1000 = 1000 / len(episodes)
    rows = []  # per repeat: one-at-a-time rate, online seconds, belief seconds, rule seconds
    # the paths take turns, so a drift in the machine's speed reaches each of them alike
    for r in range(args.repeats):
        policy = ThresholdPolicy(Belief(model.scorer), threshold, k)  # its cache starts empty
        t0 = time.perf_counter()  # 1. one at a time, the present path
        run_policy(env, policy, episodes.ids[:n1])
        one_rate = n1 / (time.perf_counter() - t0)

        t0 = time.perf_counter()  # 2. batched online through CollarScrewLine-v0
        run_pins(envs, pins, actor)
        online_s = time.perf_counter() - t0

        t0 = time.perf_counter()  # 3. batched traces
        traces = trace_arrays(list(episodes), model=model)
        belief_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        steps, verdicts = decide(Threshold(formulation, threshold, k), traces)
        formulation.expected_pins(traces, verdicts, decision_times(traces, steps))
        rule_s = time.perf_counter() - t0
        rows.append((one_rate, online_s, belief_s, rule_s))
        print(f"repeat {r + 1}/{args.repeats}: one at a time {one_rate:.1f} episodes/s, batched "
              f"online {len(pins) / online_s:.1f} pins/s ({len(pins) / online_s / one_rate:.1f}x), "
              f"traces {len(traces) / (belief_s + rule_s):.1f} episodes/s", flush=True)  # fmt: skip

    one, online, belief, rule = (np.array(c) for c in zip(*rows, strict=True))
    online_rate, trace_rate = len(pins) / online, len(episodes) / (belief + rule)

    def spread(x: np.ndarray, unit: str, digits: int = 1) -> str:
        return f"{np.median(x):8.{digits}f} {unit} (median; {x.min():.{digits}f} to {x.max():.{digits}f})"

    print(f"median of {args.repeats} repeats, ratios taken within each repeat:")
    print(f"one at a time (CollarScrew-v0, run_policy, {n1} episodes): {spread(one, 'episodes/s')}")
    print(f"batched online ({args.envs} envs, pins with retries): {spread(online_rate, 'pins/s')}, "
          f"{spread(online_rate / one, 'x')}")  # fmt: skip
    print(f"batched traces (beliefs {np.median(belief):.1f} s once, rule {np.median(rule):.2f} s): "
          f"{spread(trace_rate, 'episodes/s')}, {spread(trace_rate / one, 'x')}")  # fmt: skip
    print(f"every policy ({n_policies}) on 1000 episodes (goal: 300 s): batched online "
          f"{spread(n_policies * online * per_1000, 's', 0)}; batched traces "
          f"{spread((belief + n_policies * rule) * per_1000, 's', 0)}; one at a time "
          f"{spread(n_policies * 1000 / one, 's', 0)}")  # fmt: skip


if __name__ == "__main__":
    main()
