"""Simulator speed: simulated seconds per CPU second for whole episodes, and the simulator's
physics step rate against bare ``mujoco.mj_step`` on the same model, measured in one run.

    python benchmarks/bench_sim.py [--episodes 6]

CPU time (``time.process_time``) is reported beside wall time: on a shared machine it is
the figure that says what one core does. Goal: a 60 s episode in at most 0.3 s of one core.
"""

from __future__ import annotations

import copy
import time

import mujoco
import numpy as np
from arguments import at_least, goal, parser_for  # beside this script

from collar_gym.simulation import Simulator, episode_conditions


def main() -> None:
    parser = parser_for(__doc__)
    parser.add_argument("--episodes", type=at_least(1), default=6, help="episodes simulated")
    parser.add_argument(
        "--seed", type=at_least(0), default=0, help="seed of the episodes' conditions"
    )
    args = parser.parse_args()

    sim = Simulator()
    p = sim.params
    conditions = episode_conditions(args.episodes, args.seed, p)

    # whole episodes, one core
    sim_s = cpu_s = wall_s = 0.0
    steps = 0
    for i, c in enumerate(conditions):
        wall0, cpu0 = time.perf_counter(), time.process_time()
        episode = sim.run(c, f"bench{i}")
        wall_s += time.perf_counter() - wall0
        cpu_s += time.process_time() - cpu0
        sim_s += episode.duration
        steps += len(episode)
    print(
        f"episodes: {args.episodes}, {sim_s:.1f} simulated s, mean length {sim_s / args.episodes:.1f} s"
    )
    print(
        f"  real-time factor: {sim_s / cpu_s:.0f}x per CPU second ({sim_s / wall_s:.0f}x per wall second)"
    )
    print(f"  one 60 s episode: {60 * cpu_s / sim_s:.3f} CPU s ({60 * wall_s / sim_s:.3f} wall s)")
    print(goal("CPU s of one 60 s episode", 60 * cpu_s / sim_s, "<=", 0.3, " s"))

    # bare mj_step on the same model from a mid-episode state (collar on the pin, in contact)
    live = sim.start(conditions[0], "bare")
    while live.phase != "screwing":
        live.step()
    model, data = copy.copy(live.model), copy.copy(live.data)
    n_bare = steps * p.substeps
    cpu0 = time.process_time()
    mujoco.mj_step(model, data, n_bare)
    bare_cpu = time.process_time() - cpu0
    bare_rate = n_bare / bare_cpu
    sim_rate = steps * p.substeps / cpu_s
    print(
        f"physics steps/CPU s: simulator {sim_rate:,.0f}, bare mj_step {bare_rate:,.0f} "
        f"(simulator at {sim_rate / bare_rate:.2f}x of bare; control cycles/s {steps / cpu_s:,.0f})"
    )
    print(
        f"  contacts in the bare run's state: {data.ncon}, timestep {p.timestep * 1e3:g} ms, "
        f"{p.substeps} steps per 12 ms cycle"
    )
    np.testing.assert_equal(episode.signals.shape[1], 18)


if __name__ == "__main__":
    main()
