"""Evaluation speed: batched (one forward pass for all environments per step) against the
present one-episode-at-a-time path, in the same run.

With the same streaming belief model and threshold rule:

1. **one at a time** (the present path, :func:`agents.evaluation.run_policy`): one
   ``CollarScrew-v0``, a :class:`~agents.policies.ThresholdPolicy` on a
   :class:`~agents.common.belief.Belief` over the model's :class:`StreamingScorer`, each
   episode played to its decision: one attempt;
2. **batched online** (:func:`agents.batched.run_pins` with a
   :class:`~agents.batched.StreamingRuleActor`): ``--envs`` ``CollarScrewLine-v0``
   environments, their new blocks scored in one forward pass per step;
3. **batched traces** (what the benchmark does, :mod:`agents.stopping`): the model's batch
   forward over the episodes, then the rule vectorised over them.

The ratios compare like with like: all three paths play the same first ``--one-at-a-time``
episodes (the slow path cannot play them all), one attempt each (the batched online path's
environments with ``max_aborts=1``), in attempts per second. The batched online path then
uses at most that many environments. The benchmark's own workload is timed beside them:
the batched paths on all ``--episodes`` episodes, each a pin with its retries
(``max_aborts`` of :data:`~collar_gym.DEFAULT_LINE_COSTS`), in pins and attempts per second
(an attempt of a pin is the counted ``PinPlay.attempts``), and the seconds every policy of
the benchmark would take on 1000 episodes along each path (an absolute goal: 300 s, judged
on the batched online path's median and printed as met or missed; the one-at-a-time path's
extrapolated from its attempts per second to the online play's attempts).

Each path plays one episode untimed first (its first call pays lazy imports and set-up).
The paths take turns, ``--repeats`` times (the shared machine's speed drifts by tens of
percent within minutes). Prints each repeat's rates, then the medians (and ranges) of the
rates, of the ratios to the one-at-a-time path taken within each repeat, and of the
seconds.

Run: ``python benchmarks/bench_eval.py [--episodes 1000] [--inputs ft+kin] [--envs 64]
[--repeats 3] [--one-at-a-time 100] [--data DIR] [--episodes-from DIR]`` (default: the
default dataset's training split trains the model; the benchmark's fresh simulated set,
generated and cached on first use, is evaluated).
"""

from __future__ import annotations

import time
from dataclasses import replace

import gymnasium as gym
import numpy as np
from arguments import at_least, goal, load_data, parser_for  # beside this script

from agents.batched import StreamingRuleActor, run_pins
from agents.benchmark import EARLY, BenchmarkConfig
from agents.common.belief import Belief
from agents.evaluation import run_policy
from agents.policies import ThresholdPolicy
from agents.stopping import Formulation, Threshold, decide, decision_times
from agents.trace_arrays import STRIDE, trace_arrays
from classifiers.streaming import INPUTS, StreamingBeliefModel, train_model
from collar_gym import DEFAULT_LINE_COSTS, LineCosts
from collar_gym.data import Dataset, Episode
from collar_gym.envs import CollarScrewLineEnv, retry_plan
from collar_gym.sources import describe_source


def play(
    envs: list[CollarScrewLineEnv],
    ids: list[str],
    retries: list[list[str]],
    actor: StreamingRuleActor,
) -> tuple[float, int]:
    """Wall seconds and attempts of the batched online play of a pin per id."""
    t0 = time.perf_counter()
    _, played = run_pins(envs, list(zip(ids, retries, strict=True)), actor)
    return time.perf_counter() - t0, int(played.attempts.sum())


def traced(
    episodes: list[Episode], model: StreamingBeliefModel, rule: Threshold, formulation: Formulation
) -> tuple[float, float]:
    """Wall seconds of the trace path on ``episodes``: the beliefs, then the rule."""
    t0 = time.perf_counter()
    traces = trace_arrays(episodes, model=model)
    belief_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    steps, verdicts = decide(rule, traces)
    formulation.expected_pins(traces, verdicts, decision_times(traces, steps))
    return belief_s, time.perf_counter() - t0


def main() -> None:
    parser = parser_for(__doc__)
    parser.add_argument("--episodes", type=at_least(1), default=1000,
                        help="episodes evaluated: the benchmark's workload")  # fmt: skip
    parser.add_argument(
        "--inputs",
        choices=sorted(INPUTS),
        default="ft+kin",
        help="the belief's inputs, with their default settings",
    )
    parser.add_argument("--envs", type=at_least(1), default=64,
                        help="environments of the batched online path")  # fmt: skip
    parser.add_argument("--repeats", type=at_least(1), default=3,
                        help="timings of every path, taking turns (the machine's speed drifts)")  # fmt: skip
    parser.add_argument("--one-at-a-time", type=at_least(1), default=100,
                        help="first episodes every path plays for the ratios (the one-at-a-time "
                        "path is slow)")  # fmt: skip
    parser.add_argument("--data", help="dataset folder whose training split trains the model "
                        "(default: the default dataset)")  # fmt: skip
    parser.add_argument("--episodes-from", help="dataset folder of the evaluated episodes "
                        "(default: the benchmark's cached fresh simulated set)")  # fmt: skip
    args = parser.parse_args()

    from agents.benchmark import FRESH_EPISODES, FRESH_SEED
    from collar_gym.simulation.dataset import cached_dataset

    # the named folders first: a bad one is refused before the defaults are made
    fresh = load_data(parser, "--episodes-from", args.episodes_from) if args.episodes_from else None
    dataset = load_data(parser, "--data", args.data)
    if fresh is None:
        fresh = cached_dataset(max(args.episodes, FRESH_EPISODES), FRESH_SEED)
    train, _ = dataset.train_test_split()
    episodes = list(fresh)[: args.episodes]
    ids = [e.id for e in episodes]
    n1 = min(args.one_at_a_time, len(episodes))
    evaluated = args.episodes_from or (
        f"the benchmark's fresh simulated set (seed {FRESH_SEED}, cached: {fresh.root})"
    )
    print(f"{len(episodes)} episodes of {evaluated}; {args.inputs} model trained on {len(train)} "
          f"of {describe_source(args.data)}")  # fmt: skip
    model = train_model(train, args.inputs)
    formulation = Formulation("pin")
    threshold, k = 0.9, 2
    rule = Threshold(formulation, threshold, k)

    # the environments replay the evaluated episodes beside the model's own, whose
    # training split gives them their normalisation (as the benchmark's agents are played):
    # a few evaluated episodes alone may hold too few of a class for the stratified split
    replayed = Dataset(list(train) + episodes)
    env = gym.make(
        "CollarScrew-v0",
        dataset=replayed,
        split="all",
        stride=STRIDE,
        window=64,
        channels=model.channels,
    )

    def line_envs(n: int, line_costs: LineCosts) -> list[CollarScrewLineEnv]:
        return [CollarScrewLineEnv(dataset=replayed, split="all", stride=STRIDE, window=64,
                                   channels=model.channels, line_costs=line_costs)
                for _ in range(n)]  # fmt: skip

    # the ratios' online play: one attempt per episode, as the one-at-a-time path plays it
    single = line_envs(min(args.envs, n1), replace(DEFAULT_LINE_COSTS, max_aborts=1))
    envs = line_envs(args.envs, DEFAULT_LINE_COSTS)
    # the actor's rule keeps per-environment state: its own instance
    actor = StreamingRuleActor(model, 1.0, None, Threshold(formulation, threshold, k),
                               envs[0].mean, envs[0].std, envs[0].period)  # fmt: skip
    plan = retry_plan(ids, 1)
    protocol = BenchmarkConfig()
    n_policies, n_beliefs = belief_policies(protocol), len(protocol.inputs)
    per_1000 = 1000 / len(episodes)
    # untimed: a path's first call pays its lazy imports and set-up (seconds for the traces)
    run_policy(env, ThresholdPolicy(Belief(model.scorer), threshold, k), ids[:1])
    play(single, ids[:1], [[]], actor)
    traced(episodes[:1], model, rule, formulation)
    rows = []  # per repeat: the three rates on the n1 episodes, then the workload's seconds
    # the paths take turns, so a drift in the machine's speed reaches each of them alike
    for r in range(args.repeats):
        policy = ThresholdPolicy(Belief(model.scorer), threshold, k)  # its cache starts empty
        t0 = time.perf_counter()  # 1. one at a time, the present path: an attempt an episode
        run_policy(env, policy, ids[:n1])
        one = n1 / (time.perf_counter() - t0)
        seconds, played = play(single, ids[:n1], [[]] * n1, actor)  # 2. batched online
        online1 = played / seconds
        trace1 = n1 / sum(traced(episodes[:n1], model, rule, formulation))  # 3. batched traces
        online_s, attempts = play(envs, ids, plan, actor)  # the workload: pins with retries
        belief_s, rule_s = traced(episodes, model, rule, formulation)
        rows.append((one, online1, trace1, online_s, attempts, belief_s, rule_s))
        print(f"repeat {r + 1}/{args.repeats}: first {n1} episodes, attempts/s: one at a time "
              f"{one:.1f}, batched online {online1:.1f} ({online1 / one:.1f}x), traces "
              f"{trace1:.1f} ({trace1 / one:.1f}x); all {len(ids)} as pins with retries: batched "
              f"online {len(ids) / online_s:.1f} pins/s = {attempts / online_s:.1f} attempts/s, "
              f"traces {len(ids) / (belief_s + rule_s):.1f} episodes/s", flush=True)  # fmt: skip

    one, online1, trace1, online, attempts, belief, rule_s = (
        np.array(c) for c in zip(*rows, strict=True)
    )

    def spread(x: np.ndarray, unit: str, digits: int = 1) -> str:
        return f"{np.median(x):8.{digits}f} {unit} (median; {x.min():.{digits}f} to {x.max():.{digits}f})"

    print(f"median of {args.repeats} repeats, ratios taken within each repeat")
    print(f"the first {n1} episodes, one attempt each, on every path:")
    print(f"  one at a time (CollarScrew-v0, run_policy): {spread(one, 'attempts/s')}")
    print(f"  batched online ({len(single)} envs, max_aborts 1): {spread(online1, 'attempts/s')}, "
          f"{spread(online1 / one, 'x')}")  # fmt: skip
    print(f"  batched traces: {spread(trace1, 'attempts/s')}, {spread(trace1 / one, 'x')}")
    print(f"the workload, all {len(ids)} episodes as pins with retries "
          f"({np.median(attempts) / len(ids):.2f} attempts a pin online):")  # fmt: skip
    print(f"  batched online ({args.envs} envs): {spread(len(ids) / online, 'pins/s')}, "
          f"{spread(attempts / online, 'attempts/s')}")  # fmt: skip
    print(f"  batched traces (beliefs {np.median(belief):.1f} s once, rule {np.median(rule_s):.2f} "
          f"s): {spread(len(ids) / (belief + rule_s), 'episodes/s')}")  # fmt: skip
    print(f"every policy ({n_policies}) on 1000 episodes (goal: 300 s): batched online "
          f"{spread(n_policies * online * per_1000, 's', 0)}; batched traces "
          f"{spread((n_beliefs * belief + n_policies * rule_s) * per_1000, 's', 0)} (a belief "
          f"per input set); one at a time, "
          f"the online play's attempts at its attempts/s "
          f"{spread(n_policies * attempts * per_1000 / one, 's', 0)}")  # fmt: skip
    print(goal(f"every policy on 1000 episodes, batched online (median of {args.repeats})",
               float(np.median(n_policies * online * per_1000)), "<=", 300, " s"))  # fmt: skip


def belief_policies(config: BenchmarkConfig) -> int:
    """How many of the benchmark's policies read a belief as the stream comes: on each input
    set its rules of :data:`~agents.benchmark.EARLY` and the two full-length verdicts
    (``full_length``, ``full_length_bayes``), and the RL agents on theirs.

    :param config: the benchmark's settings (the protocol's by default).
    """
    rules = [name for name in EARLY if not name.startswith("rl_")]
    agents = (len(config.rl_seeds) + config.dqn) if config.rl else 0
    return (len(rules) + 2) * len(config.inputs) + agents


if __name__ == "__main__":
    main()
