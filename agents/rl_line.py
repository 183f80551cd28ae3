"""RL on the pin level: MaskablePPO and DQN over the calibrated belief trajectory.

The agents play ``CollarScrewLine-v0`` (an abort is followed by a fresh attempt) by
replaying the fitting episodes, vectorised. :class:`BeliefTrajectory` replaces the
observation by the calibrated belief of the streaming model at the last
:data:`HISTORY` steps, the elapsed time, the process phase (one-hot), the attempts
aborted so far and whether the first contact has been seen. While training, the beliefs
are the **out-of-fold** ones (each fitting episode scored by a model that did not see
it, as a new attempt would be); at evaluation, the final model's on the test sets. The
beliefs are looked up per episode and step, precomputed by the batch forward, which
equals the streaming scorer's output at every step (tested in ``tests/test_streaming.py``).

Aborts are masked before the first contact and "mounted" always (waiting to the last
sample accepts, at the same cost as an early "mounted"): MaskablePPO (sb3-contrib) reads
:meth:`BeliefTrajectory.action_masks`; for DQN, which takes no masks, ``mask=True``
turns a masked verdict into "wait". Rewards are scaled by ``reward_scale``. Every
hyperparameter is in :class:`~agents.common.rl_config.RLConfig` (the pin level's values in
:data:`LINE_DEFAULTS`, :func:`line_config`), saved as ``rl.json`` beside the model, the
TensorBoard logs and ``learning_curve.png``.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3.common.base_class import BaseAlgorithm

from agents.common.rl_config import RLConfig, learn
from agents.stopping import PinPlay
from agents.trace_arrays import STRIDE, TraceArrays
from collar_gym.data import PHASES, Dataset
from collar_gym.envs.collar_screw_line import CollarScrewLineEnv, retry_plan

#: Belief steps in the observation.
HISTORY = 8
OBS_SIZE = 3 * HISTORY + 1 + len(PHASES) + 1 + 1 + 1
#: The pin level's hyperparameters, where they differ from :class:`RLConfig`'s defaults.
LINE_DEFAULTS: dict = dict(
    env_id="CollarScrewLine-v0", algo="maskable_ppo", observation="trajectory",
    total_timesteps=60_000, n_envs=8, stride=STRIDE, window=STRIDE, reward_scale=0.25,
    checkpoint_freq=0, gamma=0.995, n_steps=256, batch_size=256, n_epochs=5,
    buffer_size=100_000, learning_starts=1000, exploration_final_eps=0.05,
)  # fmt: skip


def line_config(**overrides: Any) -> RLConfig:
    """A pin-level :class:`RLConfig`: :data:`LINE_DEFAULTS` with ``overrides``.

    Environment ``i`` is seeded ``1000 * seed + i`` unless ``env_seed`` is given.
    """
    values = {**LINE_DEFAULTS, **overrides}
    values.setdefault("env_seed", 1000 * values.get("seed", RLConfig.seed))
    return RLConfig(**values)


class BeliefTrajectory(gym.Wrapper):
    """``CollarScrewLine-v0`` seen through the belief trajectory (see the module docstring).

    :param env: a ``CollarScrewLine-v0`` replaying the episodes of ``traces``.
    :param traces: calibrated beliefs on the step grid of the environment's stride.
    :param mask: turn verdicts before the first contact into "wait" (for DQN).
    """

    def __init__(self, env: gym.Env, traces: TraceArrays, mask: bool = False) -> None:
        super().__init__(env)
        if env.unwrapped.stride != STRIDE:
            raise ValueError(
                f"the belief trajectory needs stride {STRIDE}, got {env.unwrapped.stride}"
            )
        self.where = {eid: i for i, eid in enumerate(traces.ids)}
        self.traces = traces
        self.mask = mask
        self.observation_space = spaces.Box(-np.inf, np.inf, (OBS_SIZE,), np.float32)
        self._row, self._k, self._phase = 0, 0, "alignment"

    def _obs(self, obs: dict) -> np.ndarray:
        cal = self.traces.cal[self._row]
        k = min(self._k, self.traces.last[self._row])
        idx = np.maximum(np.arange(k - HISTORY + 1, k + 1), 0)
        phase = np.zeros(len(PHASES))
        if self._phase in PHASES:
            phase[PHASES.index(self._phase)] = 1.0
        contact = float(self.env.unwrapped.attempt_env.in_contact)
        k_max = float(self.env.unwrapped.line_costs.max_aborts)
        return np.concatenate(
            [cal[idx].reshape(-1), [obs["elapsed"][0] / 60.0], phase, [obs["attempt"][0] / k_max],
             [contact], [float(self.env.unwrapped.at_end)]],
        ).astype(np.float32)  # fmt: skip

    def _follow(self, info: dict, new_attempt: bool) -> None:
        if new_attempt:
            self._row, self._k = self.where[info["episode_id"]], 0
        else:
            self._k += 1
        self._phase = info.get("phase", self._phase)

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self._follow(info, True)
        return self._obs(obs), info

    def step(self, action):
        action = int(action)
        if self.mask and action != 0 and not self.action_masks()[action]:
            action = 0
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._follow(info, info["attempt_ended"])
        return self._obs(obs), reward, terminated, truncated, info

    def action_masks(self) -> np.ndarray:
        """Aborts only from the first contact on, "mounted" never (MaskablePPO's hook).

        An accepted attempt runs to its end, so "mounted" before the last sample costs
        what waiting to the end (an accept) costs: masking it leaves the agent one way to
        accept and no early commitment to collapse onto.
        """
        masks = self.env.unwrapped.action_masks()
        masks[1] = False
        return masks


def make_line_env(episodes: Dataset, traces: TraceArrays, scale: float, mask: bool) -> gym.Env:
    """A pin-level replay of ``episodes`` (all of them), seen through the belief trajectory."""
    env = CollarScrewLineEnv(dataset=episodes, split="all", stride=STRIDE, window=STRIDE,
                             channels="ft", reward_scale=scale)  # fmt: skip
    return BeliefTrajectory(env, traces, mask)


def train(
    config: RLConfig,
    episodes: Dataset,
    traces: TraceArrays,
    out: str | Path,
    progress: Callable[[str], None] = print,
) -> BaseAlgorithm:
    """Train one agent; write ``rl.json``, ``model.zip``, ``tensorboard/``, ``learning_curve.png``.

    :param config: the run (``env_id`` ``"CollarScrewLine-v0"``: see :func:`line_config`).
    :param episodes: the episodes replayed; ``traces``: their beliefs.
    :param out: the run's folder.
    :param progress: receives a line.
    """
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    if config.env_id != "CollarScrewLine-v0" or (config.stride, config.window) != (STRIDE, STRIDE):
        raise ValueError(
            f"agents.rl_line trains on CollarScrewLine-v0 with stride and window {STRIDE}, "
            f"not {config.env_id} with {config.stride} and {config.window}"
        )
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    mask = config.algo == "dqn"
    env_seed = config.resolved().env_seed

    def one(i: int):
        def make():
            env = Monitor(make_line_env(episodes, traces, config.reward_scale, mask),
                          str(out / f"monitor_{i}"))  # fmt: skip
            env.reset(seed=env_seed + i)
            return env

        return make

    venv = DummyVecEnv([one(i) for i in range(config.n_envs)])
    progress(
        f"  RL: {config.algo} seed {config.seed}, {config.total_timesteps} steps, {config.n_envs} envs"
    )
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # small networks: one thread is faster on a shared machine
    try:
        model = learn(config, venv, out)
    finally:
        torch.set_num_threads(threads)
    venv.close()
    learning_curve(out, config)
    return model


def learning_curve(folder: Path, config: RLConfig) -> Path:
    """Episode (pin) return against environment steps, from the Monitor logs, as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = []
    for f in sorted(folder.glob("monitor_*.monitor.csv")):
        data = np.genfromtxt(f, delimiter=",", skip_header=2, ndmin=2)
        if data.size:
            rows.append(data)
    fig, ax = plt.subplots(figsize=(6.5, 4))
    if rows:
        data = np.concatenate(rows)
        data = data[np.argsort(data[:, 2])]
        steps = np.cumsum(data[:, 1])
        window = max(1, len(data) // 30)
        smooth = np.convolve(data[:, 0], np.ones(window) / window, mode="valid")
        ax.plot(steps[window - 1 :], smooth / config.reward_scale)
    ax.set_xlabel("environment steps")
    ax.set_ylabel("pin return (minus cost), running mean")
    ax.set_title(f"{config.algo}, seed {config.seed}")
    fig.tight_layout()
    path = folder / "learning_curve.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def train_agents(oof: TraceArrays, fitting, config, out: Path, progress=print) -> dict:
    """The benchmark's agents: MaskablePPO for each seed of ``config.rl_seeds``, DQN for the first."""
    episodes = Dataset(list(fitting))
    agents = {}
    for seed in config.rl_seeds:
        s = line_config(total_timesteps=config.rl_timesteps, seed=seed)
        agents[f"rl_ppo_s{seed}"] = train(s, episodes, oof, out / f"ppo_s{seed}", progress)
    s = line_config(algo="dqn", total_timesteps=config.rl_timesteps, seed=config.rl_seeds[0])
    agents[f"rl_dqn_s{config.rl_seeds[0]}"] = train(
        s, episodes, oof, out / f"dqn_s{config.rl_seeds[0]}", progress
    )
    return agents


def evaluate_agent(
    model, episodes, traces: TraceArrays, retry_seed: int, fitting=(), n_envs: int = 64
) -> tuple[np.ndarray, np.ndarray, PinPlay]:
    """Play every pin of ``episodes`` (pin ``i`` starts with episode ``i``, retries from the
    fixed plan), all envs acting in one batched forward per step.

    :param fitting: episodes added to the replayed dataset (its split gives the environment
        its normalisation, which the belief observation does not read).
    :return: first attempts' decision steps and verdicts, and the pins as played (costs,
        attempts, manual rework).
    """
    from agents.batched import run_pins

    data = Dataset(list(fitting) + list(episodes))
    plan = retry_plan(traces.ids, retry_seed)
    envs = [make_line_env(data, traces, 1.0, mask=True) for _ in range(min(n_envs, len(traces)))]

    # DQN takes no masks: its wrapper (mask=True) turns masked verdicts into waits
    masked = "action_masks" in inspect.signature(model.predict).parameters

    def act(obs: np.ndarray, masks: np.ndarray) -> np.ndarray:
        extra = {"action_masks": masks} if masked else {}
        actions, _ = model.predict(obs, deterministic=True, **extra)
        return np.asarray(actions)

    pins = [(eid, plan[i]) for i, eid in enumerate(traces.ids)]
    first, played = run_pins(envs, pins, act)
    steps = np.array([first[i]["step"] for i in range(len(pins))])
    verdicts = np.array([first[i]["verdict"] for i in range(len(pins))])
    return steps, verdicts, played
