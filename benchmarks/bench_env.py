"""Speed and memory of CollarScrew-v0's replay source, against CartPole-v1 in the same run.

Measures, all environments made through ``gymnasium.make`` / ``gymnasium.make_vec``:

1. steps per second of one environment, CollarScrew-v0 (replay) over CartPole-v1, for three
   action streams drawn in advance: uniform random actions (CartPole's usual benchmark; most
   CollarScrew episodes then end on their first step, so it times ``reset`` too), a policy
   that waits with probability 0.99, and waiting only (streaming whole recordings);
2. the same for ``make_vec`` with 8 environments: its default (CollarScrew-v0's native vector
   entry point, :class:`~collar_gym.envs.vector.CollarScrewVectorEnv`) against CartPole-v1's
   ``SyncVectorEnv`` and its own native vector env, then both in sync and async mode;
3. memory: the PSS and RSS (``/proc/<pid>/smaps_rollup``) of 8 async (spawned subprocess)
   environments, which share the dataset's memory-mapped cache, against one such
   environment plus 7 bare interpreters (spawned processes that import the same modules,
   gymnasium and collar_gym, and make no environment).

Goals, each printed as met or missed: a step rate at least 1.5x CartPole-v1's
(:data:`RATE_GOAL`), judged on one environment and on ``make_vec``'s default against
CartPole-v1's ``SyncVectorEnv`` (the ratios to CartPole-v1's numpy vector env, and those of
Gymnasium's sync and async vector envs around ours, are printed without a verdict); the 8
environments' PSS under 2x (:data:`MEMORY_GOAL`; RSS, which counts a shared page once per
process that touched it, is printed beside it).

Run: ``python benchmarks/bench_env.py [--dataset PATH]`` (default: the
embedded default dataset, generated and cached on first use).
"""

from __future__ import annotations

import multiprocessing as mp
import time
from collections.abc import Callable

import gymnasium as gym
import numpy as np
from arguments import at_least, goal, load_data, parser_for, verdict  # beside this script

from collar_gym.sources import describe_source

ENV_ID = "collar_gym:CollarScrew-v0"
WORKERS = 8
#: The goals: our step rate at least this multiple of CartPole-v1's (one env, and make_vec's
#: default against CartPole-v1's SyncVectorEnv); the 8 envs' PSS under this multiple of one
#: env's and 7 bare interpreters'.
RATE_GOAL = 1.5
MEMORY_GOAL = 2.0


def policies(n: int, seed: int = 0) -> dict[str, Callable[[int], np.ndarray]]:
    """Action streams by name: a function of the number of actions of the env's space."""
    rng = np.random.default_rng(seed)
    return {
        "random": lambda k: rng.integers(0, k, n),
        "mostly wait": lambda k: np.where(rng.random(n) < 0.99, 0, rng.integers(1, k, n)),
        "wait": lambda k: np.zeros(n, dtype=np.int64),
    }


def step_rate(env: gym.Env, actions: np.ndarray) -> float:
    """Steps per second of one environment, resetting whenever an episode ends."""
    env.reset(seed=0)
    step, reset = env.step, env.reset
    actions = actions.tolist()
    start = time.perf_counter()
    for action in actions:
        _, _, terminated, truncated, _ = step(action)
        if terminated or truncated:
            reset()
    return len(actions) / (time.perf_counter() - start)


def vec_step_rate(envs: gym.vector.VectorEnv, actions: np.ndarray) -> float:
    """Environment steps per second of a vector environment (it resets by itself)."""
    envs.reset(seed=0)
    batches = actions[: len(actions) // envs.num_envs * envs.num_envs].reshape(-1, envs.num_envs)
    start = time.perf_counter()
    for batch in batches:
        envs.step(batch)
    return batches.size / (time.perf_counter() - start)


class DropInfo(gym.Wrapper):
    """Diagnostic: the environment with an empty ``info``, to show what batching info costs."""

    def step(self, action):
        obs, reward, terminated, truncated, _ = self.env.step(action)
        return obs, reward, terminated, truncated, {}


def memory_kb(pid: int) -> dict[str, int]:
    """PSS and RSS of a process in kB."""
    fields = {}
    with open(f"/proc/{pid}/smaps_rollup") as f:
        for line in f:
            key, _, rest = line.partition(":")
            if key in ("Pss", "Rss"):
                fields[key] = int(rest.split()[0])
    return fields


def bare_interpreter(ready, stop) -> None:
    """A worker's interpreter without an environment: the same imports, then idle."""
    import gymnasium  # noqa: F401

    import collar_gym.envs.collar_screw  # noqa: F401

    ready.set()
    stop.wait()


def memory_of_workers(dataset: str | None, n_envs: int, n_bare: int) -> dict[str, int]:
    """Summed PSS/RSS of ``n_envs`` async environments and ``n_bare`` bare interpreters."""
    ctx = mp.get_context("spawn")
    stop = ctx.Event()
    bare = []
    for _ in range(n_bare):
        ready = ctx.Event()
        process = ctx.Process(target=bare_interpreter, args=(ready, stop), daemon=True)
        process.start()
        bare.append((process, ready))
    envs = gym.make_vec(
        ENV_ID, num_envs=n_envs, vectorization_mode="async",
        vector_kwargs={"context": "spawn"}, dataset=dataset,
    )  # fmt: skip
    try:
        envs.reset(seed=0)
        # stream through several episodes per worker so their pages are really touched
        for _ in range(2000):
            envs.step(np.zeros(n_envs, dtype=np.int64))
        for _, ready in bare:
            ready.wait(timeout=300)
        pids = [p.pid for p in envs.processes] + [p.pid for p, _ in bare]
        totals = {"Pss": 0, "Rss": 0}
        for pid in pids:
            for key, value in memory_kb(pid).items():
                totals[key] += value
        return totals
    finally:
        envs.close()
        stop.set()
        for process, _ in bare:
            process.join(timeout=30)


def compare(
    label: str,
    rounds: int,
    ours: Callable[[], float],
    theirs: Callable[[], float],
    judged: bool = False,
) -> None:
    """Print the best rate of each over interleaved rounds (load from others hits both).

    :param judged: whether the ratio is one the goal (:data:`RATE_GOAL`) is judged on; the
        others (against CartPole-v1's numpy vector env, Gymnasium's own vector envs around
        ours, a diagnostic) are printed without a verdict.
    """
    best = [0.0, 0.0]
    for _ in range(rounds):
        best = [max(best[0], ours()), max(best[1], theirs())]
    ratio = best[0] / best[1]
    judgement = f" (goal >= {RATE_GOAL:g}x: {verdict(ratio, '>=', RATE_GOAL)})" if judged else ""
    print(f"{label:48s}: CollarScrew {best[0]:9.0f} steps/s, CartPole {best[1]:9.0f} steps/s, "
          f"ratio {ratio:.2f}{judgement}")  # fmt: skip


def single_rates(dataset: str | None, steps: int, rounds: int) -> None:
    env = gym.make(ENV_ID, dataset=dataset)
    base = env.unwrapped
    print(f"data: {describe_source(dataset)}")
    print(f"CollarScrew-v0: {len(base.dataset)} training episodes, {len(base._source.table.data)} table "
          f"rows, window {base.window}; best of {rounds} interleaved rounds")  # fmt: skip
    cartpole = gym.make("CartPole-v1")
    for name, draw in policies(steps).items():
        compare(f"single env, {name}", rounds,
                lambda d=draw: step_rate(env, d(4)), lambda d=draw: step_rate(cartpole, d(2)),
                judged=True)  # fmt: skip
    env.close()


def native_rates(dataset: str | None, steps: int, rounds: int) -> None:
    """``make_vec``'s default for both: CollarScrew-v0's and CartPole-v1's native vector envs."""
    ours = gym.make_vec(ENV_ID, WORKERS, dataset=dataset)
    for label, mode in (("sync", "sync"), ("native", None)):
        theirs = gym.make_vec("CartPole-v1", WORKERS, mode)
        for name, draw in policies(steps).items():
            compare(f"make_vec({WORKERS}) native vs CartPole {label}, {name}", rounds,
                    lambda d=draw: vec_step_rate(ours, d(4)),
                    lambda d=draw, t=theirs: vec_step_rate(t, d(2)),
                    judged=mode == "sync")  # fmt: skip
        theirs.close()
    ours.close()


def vector_rates(dataset: str | None, mode: str, steps: int, rounds: int) -> None:
    ours = gym.make_vec(ENV_ID, WORKERS, mode, dataset=dataset)
    theirs = gym.make_vec("CartPole-v1", WORKERS, mode)
    for name, draw in policies(steps).items():
        compare(f"make_vec({WORKERS}) {mode}, {name}", rounds,
                lambda d=draw: vec_step_rate(ours, d(4)), lambda d=draw: vec_step_rate(theirs, d(2)))  # fmt: skip
    ours.close()
    if mode == "sync":
        # where the vector time goes: gymnasium batches every info key of every env per step
        lean = gym.make_vec(ENV_ID, WORKERS, mode, wrappers=[DropInfo], dataset=dataset)
        draw = policies(steps)["wait"]
        compare(f"make_vec({WORKERS}) {mode}, wait, info dropped (diagnostic)", rounds,
                lambda: vec_step_rate(lean, draw(4)), lambda: vec_step_rate(theirs, draw(2)))  # fmt: skip
        lean.close()
    theirs.close()


def main() -> None:
    parser = parser_for(__doc__)
    parser.add_argument(
        "--dataset", default=None, help="dataset folder (default: the default dataset)"
    )
    parser.add_argument(
        "--steps", type=at_least(100), default=100_000, help="steps per single-env measurement"
    )
    parser.add_argument(
        "--vec-steps", type=at_least(80), default=24_000, help="env steps per vector measurement"
    )
    parser.add_argument(
        "--rounds", type=at_least(1), default=3, help="repeats of each measurement (best kept)"
    )
    parser.add_argument("--skip-memory", action="store_true", help="skip the memory measurement")
    args = parser.parse_args()
    if args.dataset is not None:  # a folder that cannot be loaded: one line, before any work
        load_data(parser, "--dataset", args.dataset)

    single_rates(args.dataset, args.steps, args.rounds)  # also stores the dataset's shared table
    native_rates(args.dataset, args.vec_steps, args.rounds)
    for mode in ("sync", "async"):
        vector_rates(args.dataset, mode, args.vec_steps, args.rounds)
    if not args.skip_memory:
        eight = memory_of_workers(args.dataset, WORKERS, 0)
        one = memory_of_workers(args.dataset, 1, WORKERS - 1)
        for key in ("Pss", "Rss"):
            print(f"memory {key}: {WORKERS} envs {eight[key] / 1024:7.1f} MiB, 1 env + {WORKERS - 1} "
                  f"bare interpreters {one[key] / 1024:7.1f} MiB, ratio {eight[key] / one[key]:.2f}")  # fmt: skip
        # RSS counts a shared page in every process that touched it; PSS shares it out
        print(goal(f"PSS of {WORKERS} envs over 1 env + {WORKERS - 1} bare interpreters",
                   eight["Pss"] / one["Pss"], "<", MEMORY_GOAL, "x"))  # fmt: skip


if __name__ == "__main__":
    main()
