"""Peak memory of training the streaming belief and of building a replay environment, each
against the data's own in the same run.

Fresh processes, one after the other, on the same episodes (the default dataset's training
split plus ``--extra`` simulated episodes of the benchmark's extra fitting seed,
:data:`agents.benchmark.TRAIN_SIM_SEED`, simulated into the cache on first use):

1. *data*: loads the episodes and computes their block features (what any training
   starts from);
2. *train*: the same, then :func:`classifiers.streaming.train_model` for ``--inputs``;
3. *load*: loads the episodes alone;
4. *env*: the same, then a ``CollarScrewLine-v0`` replaying them all (``split="all"``, the
   F/T channels, window and stride one belief block: what the RL agents are played
   through), whose in-memory table normalises every episode (statistics fitted on its
   training split).

Each reports its own peak resident memory (``VmHWM`` of ``/proc/self/status``: a fresh
interpreter's starts at its exec; a child's ``ru_maxrss`` would also count its parent's
peak). Printed: the peaks, the float32 inputs the network is trained on (blocks x
inputs read x 4 bytes: what training must hold), training's extra memory (train peak minus
data peak) as a multiple of them, the training time as a multiple of the data role's block
features pass on the same episodes, and the environment's extra memory (env
peak minus load peak) as a multiple of its float32 table.

    python benchmarks/bench_memory.py [--extra 1000] [--inputs ft+kin]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time

from arguments import at_least, parser_for  # beside this script


def episodes(extra: int, seed: int, cached: int) -> list:
    from collar_gym.simulation.dataset import cached_dataset
    from collar_gym.sources import resolve_dataset

    train = list(resolve_dataset().split("train"))
    if extra:
        # the first episodes of a seed do not depend on how many are drawn: reuse the
        # benchmark's cached ``cached`` where they suffice
        train += list(cached_dataset(max(extra, cached), seed))[:extra]
    return train


def peak_bytes() -> int:
    """This process's peak resident memory since its exec (Linux's ``VmHWM``)."""
    with open("/proc/self/status") as status:
        for line in status:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) * 1024  # in kB
    raise RuntimeError("no VmHWM in /proc/self/status: the peak needs Linux")


def worker(role: str, extra: int, inputs: str, seed: int, cached: int) -> dict:
    """One measurement in this process: its figures as a dict."""
    data = episodes(extra, seed, cached)
    out: dict = {"episodes": len(data)}
    if role in ("load", "env"):
        # both import the same modules, so the two peaks differ by the environment alone
        from classifiers.stream_features import BLOCK  # the RL agents' window and stride
        from collar_gym.data import Dataset
        from collar_gym.envs import CollarScrewLineEnv
        from collar_gym.envs.replay import memory_table

        if role == "env":
            dataset = Dataset(data)
            env = CollarScrewLineEnv(dataset=dataset, split="all", channels="ft",
                                     window=BLOCK, stride=BLOCK)  # fmt: skip
            # the table the environment built (cached per dataset object), not a second one
            table, _ = memory_table(dataset, dataset, env.channels, BLOCK)
            out["table_bytes"] = table.data.nbytes
        return out | {"peak_bytes": peak_bytes()}
    from classifiers.stream_features import block_features
    from classifiers.streaming import INPUTS, episode_streams, train_model

    start = time.perf_counter()
    features = [block_features(s) for s in episode_streams(data, INPUTS[inputs])]
    out["features_seconds"] = time.perf_counter() - start  # the data's: training's reference
    out["blocks"] = sum(len(f) for f in features)
    if role == "train":
        start = time.perf_counter()
        model = train_model(data, inputs)
        out |= {"seconds": time.perf_counter() - start, "inputs_read": len(model.columns)}
    return out | {"peak_bytes": peak_bytes()}


def extra_set() -> tuple[int, int]:
    """The benchmark's extra fitting seed and how many episodes of it its default run caches
    (read in the parent, so the measured processes import only what they use)."""
    from agents.benchmark import TRAIN_SIM_SEED, BenchmarkConfig

    return TRAIN_SIM_SEED, BenchmarkConfig().policy_episodes


def measure(role: str, extra: int, inputs: str) -> dict:
    """:func:`worker` in a fresh interpreter (a peak is per process)."""
    seed, cached = extra_set()
    flags = ["--worker", role, "--extra", str(extra), "--inputs", inputs,
             "--seed", str(seed), "--cached", str(cached)]  # fmt: skip
    # stdout carries the figures; stderr passes through, so a child's error is seen
    done = subprocess.run([sys.executable, __file__, *flags], stdout=subprocess.PIPE, text=True)
    if done.returncode:
        sys.exit(f"the {role} measurement failed (exit status {done.returncode}): see above")
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> None:
    from classifiers.streaming import INPUTS

    parser = parser_for(__doc__)
    parser.add_argument("--extra", type=at_least(0), default=1000, help="simulated episodes added")
    parser.add_argument(
        "--inputs", choices=sorted(INPUTS), default="ft+kin", help="the belief's input set"
    )
    parser.add_argument(
        "--worker", choices=("data", "train", "load", "env"), help=argparse.SUPPRESS
    )
    parser.add_argument("--seed", type=int, help=argparse.SUPPRESS)
    parser.add_argument("--cached", type=int, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        print(json.dumps(worker(args.worker, args.extra, args.inputs, args.seed, args.cached)))
        return
    from collar_gym.paths import cache_dir
    from collar_gym.sources import describe_source

    print(f"data: the training split of {describe_source()}")
    if args.extra:
        seed, cached = extra_set()
        print(f"  and the first {args.extra} of {max(args.extra, cached)} episodes of seed {seed}, "
              f"simulated into {cache_dir()} on first use")  # fmt: skip
    print(f"loading {args.extra} extra episodes and their features (data) ...", flush=True)
    data = measure("data", args.extra, args.inputs)
    print(f"training the {args.inputs} streaming model (train) ...", flush=True)
    train = measure("train", args.extra, args.inputs)
    gib = 2.0**30
    inputs_bytes = train["blocks"] * train["inputs_read"] * 4
    extra_bytes = train["peak_bytes"] - data["peak_bytes"]
    print(f"{train['episodes']} episodes, {train['blocks']} blocks, {train['inputs_read']} inputs")
    print(f"  data peak   {data['peak_bytes'] / gib:6.2f} GiB")
    print(f"  train peak  {train['peak_bytes'] / gib:6.2f} GiB (training {train['seconds']:.0f} s = "
          f"{train['seconds'] / data['features_seconds']:.1f}x the data's block features pass)")  # fmt: skip
    print(f"  float32 inputs {inputs_bytes / gib:6.2f} GiB; training's extra memory "
          f"{extra_bytes / gib:.2f} GiB = {extra_bytes / inputs_bytes:.1f}x the inputs")  # fmt: skip
    print("loading the episodes (load), then building a replay environment of them all (env) ...",
          flush=True)  # fmt: skip
    load = measure("load", args.extra, args.inputs)
    env = measure("env", args.extra, args.inputs)
    env_extra = env["peak_bytes"] - load["peak_bytes"]
    print(f"  load peak   {load['peak_bytes'] / gib:6.2f} GiB")
    print(f"  env peak    {env['peak_bytes'] / gib:6.2f} GiB; its float32 table "
          f"{env['table_bytes'] / gib:.2f} GiB; the environment's extra memory "
          f"{env_extra / gib:.2f} GiB = {env_extra / env['table_bytes']:.1f}x the table")  # fmt: skip


if __name__ == "__main__":
    main()
