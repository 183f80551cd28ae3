"""RL on the pin level: MaskablePPO and DQN over the calibrated belief trajectory.

The agents play ``CollarScrewLine-v0`` (an abort is followed by a fresh attempt) by
replaying the episodes it is given, vectorised. :class:`BeliefTrajectory` replaces the
observation by the calibrated belief of the streaming model at the last
:data:`HISTORY` steps, the elapsed time, the process phase (one-hot), the attempts
aborted so far and whether the first contact has been seen; with the ``"trajectory+lsmc"``
observation (:data:`LINE_DEFAULTS`) also the advice of the least-squares stopping rule
fitted on the run's fitting traces (:func:`fit_advice`; its validation pins left out, so the
model is chosen on pins the advice never saw): its regressed cost of stopping now minus
its regressed cost-to-go, and the first. The agent still learns when to abort; the advice
is a summary of the belief it would otherwise have to regress from its own noisy returns
(with it, PPO seed 0 left the poor optimum it had kept on the benchmark's data). While
training, the fitting episodes' beliefs are the **out-of-fold** ones (each scored by a
model that did not see it, as a new attempt would be) and those of any extra simulated
episodes the final model's, which never saw them either; at evaluation, the final model's
on the test sets. The beliefs are looked up per episode and step, precomputed by the batch
forward, which equals the streaming scorer's output at every step (tested in
``tests/test_streaming.py``).

Aborts are masked before the first contact and "mounted" always (waiting to the last
sample accepts, at the same cost as an early "mounted"): MaskablePPO (sb3-contrib) reads
:meth:`BeliefTrajectory.action_masks`; for DQN, which takes no masks, ``mask=True``
turns a masked verdict into "wait". With ``actions="halt"`` (MaskablePPO's default here)
the agent has two actions, wait or abort, and an abort takes the procedure of the lower
expected cost under the belief (:meth:`BeliefTrajectory.abort_verdict`); DQN keeps the
environment's four. With ``jams_first`` (:data:`LINE_DEFAULTS`) an abort before the
recording's last step may only be the jam's, as for the rules of
:class:`~agents.stopping.JamsFirst`, and a repeated wait stops at that last step, where the
belief is the end head's verdict and any abort is allowed. Rewards are scaled by
``reward_scale``. Every hyperparameter is in :class:`~agents.common.rl_config.RLConfig`
(the pin level's values in :data:`LINE_DEFAULTS`, :func:`line_config`), saved as
``rl.json`` beside the model, the TensorBoard logs and ``learning_curve.png``.

What keeps the agents from collapsing onto one action (each measured on the benchmark's
data; see ``docs/benchmark-notes.md``): no discount (``gamma`` 1: the task's cost is the
pin's undiscounted total, and at 0.995 the defect cost of an accept, which comes at the
attempt's end, was discounted to about a third of an abort's immediate cost); a decision every
``action_repeat`` belief steps (waiting one decision longer then changes the cost by more
than the advantage estimates' noise); an initial "wait" logit ``wait_bias`` above the
verdicts' (a random policy aborts a fraction of attempts at random times instead of
every attempt at its first contact) and no entropy bonus (summed over the few hundred
steps of a pin it outweighed the costs); and the model kept is the one of the lowest cost on held-out
validation pins (:class:`SelectOnValidation`), played deterministically and scored as the
benchmark plays and scores it, the retries integrated out.
"""

from __future__ import annotations

import inspect
import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback

from agents.common.forks import side_by_side
from agents.common.rl_config import RLConfig, learn, load, refuse_earlier_run, save_model
from agents.scoring import pin_expectation
from agents.stopping import Formulation, LeastSquaresStopping, fit_rules
from agents.trace_arrays import STRIDE, TraceArrays
from classifiers.placement import torch_threads
from collar_gym.costs import DEFAULT_LINE_COSTS, JAMMED, MOUNTED, NOT_MOUNTED
from collar_gym.data import PHASES, Dataset
from collar_gym.envs.actions import verdict_action
from collar_gym.envs.collar_screw_line import CollarScrewLineEnv

#: Belief steps in the observation.
HISTORY = 8
OBS_SIZE = 3 * HISTORY + 1 + len(PHASES) + 1 + 1 + 1
#: Inputs the least-squares rule's advice adds to it (observation ``"trajectory+lsmc"``).
ADVICE_SIZE = 2
#: The unit of the regressed cost of stopping in the observation (pin costs run to about 10).
STOP_COST_UNIT = 4.0
#: The file of a run's advice (the ``"trajectory+lsmc"`` observation's rule).
ADVICE_FILE = "advice.npz"

#: The pin level's hyperparameters, where they differ from :class:`RLConfig`'s defaults.
LINE_DEFAULTS: dict = dict(
    env_id="CollarScrewLine-v0", algo="maskable_ppo", observation="trajectory+lsmc", actions="halt",
    total_timesteps=60_000, n_envs=8, stride=STRIDE, window=STRIDE, reward_scale=0.25,
    action_repeat=10, jams_first=True, checkpoint_freq=0, eval_freq=10_000, gamma=1.0, n_steps=256,
    batch_size=256, n_epochs=5, gae_lambda=0.98, ent_coef=0.0, wait_bias=4.0,
    buffer_size=100_000, learning_starts=1000, exploration_final_eps=0.05,
)  # fmt: skip


def line_config(**overrides: Any) -> RLConfig:
    """A pin-level :class:`RLConfig`: :data:`LINE_DEFAULTS` with ``overrides``.

    Environment ``i`` is seeded ``1000 * seed + i`` unless ``env_seed`` is given.
    """
    values = {**LINE_DEFAULTS, **overrides}
    values.setdefault("env_seed", 1000 * values.get("seed", RLConfig.seed))
    return RLConfig(**values)


class BeliefTrajectory(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """``CollarScrewLine-v0`` seen through the belief trajectory (see the module docstring).

    :param env: a ``CollarScrewLine-v0`` replaying the episodes of ``traces``.
    :param traces: calibrated beliefs on the step grid of the environment's stride.
    :param mask: turn every action :meth:`action_masks` masks into "wait" (for DQN, which
        takes no masks): aborts before the first contact, "mounted" always, and with
        ``jams_first`` an early abort that is not the jam's.
    :param repeat: environment steps one "wait" covers (it stops early where the attempt
        ends); ``info["belief_step"]`` is the belief step of the last step it covered.
    :param halt: two actions, wait or abort, the abort taking the procedure of the lower
        expected cost under the belief now (:meth:`abort_verdict`); else the
        environment's four.
    :param advice: a least-squares stopping rule fitted on the agent's fitting traces: the
        observation then ends with its regressed cost of stopping now minus its regressed
        cost-to-go, and the first in units of :data:`STOP_COST_UNIT` (both 0 before the
        first contact).
    :param jams_first: before the recording's last step, allow an abort only as "jammed"
        (``halt``: only where the cheaper procedure under the belief is the jam's), as
        :class:`~agents.stopping.JamsFirst` does for the rules; a repeated wait then also
        stops at the last step, where every abort is allowed.
    """

    def __init__(
        self,
        env: gym.Env,
        traces: TraceArrays,
        mask: bool = False,
        repeat: int = 1,
        halt: bool = False,
        advice: LeastSquaresStopping | None = None,
        jams_first: bool = False,
    ) -> None:
        gym.utils.RecordConstructorArgs.__init__(
            self,
            traces=traces,
            mask=mask,
            repeat=repeat,
            halt=halt,
            advice=advice,
            jams_first=jams_first,
        )  # what env.spec records of the wrapper
        gym.Wrapper.__init__(self, env)
        self.jams_first = jams_first
        if int(repeat) != repeat or repeat < 1:
            raise ValueError(f"repeat must be a positive integer, got {repeat!r}")
        self.repeat = int(repeat)
        self.halt = halt
        if halt:
            self.action_space = spaces.Discrete(2)
            # each abort procedure's cost on each true outcome (columns: not mounted, jammed)
            self._abort = env.unwrapped.line_costs.abort_cost()[:, [NOT_MOUNTED, JAMMED]]
        if env.unwrapped.stride != STRIDE:
            raise ValueError(
                f"the belief trajectory needs stride {STRIDE}, got {env.unwrapped.stride}"
            )
        self.where = {eid: i for i, eid in enumerate(traces.ids)}
        self.traces = traces
        self.mask = mask
        self.advice = advice
        size = OBS_SIZE + (ADVICE_SIZE if advice is not None else 0)
        self.observation_space = spaces.Box(-np.inf, np.inf, (size,), np.float32)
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
        parts = [cal[idx].reshape(-1), [obs["elapsed"][0] / 60.0], phase,
                 [obs["attempt"][0] / k_max], [contact], [float(self.env.unwrapped.at_end)]]  # fmt: skip
        if self.advice is not None:
            parts.append(self._advised[k])
        return np.concatenate(parts).astype(np.float32)

    def _advise(self, row: int) -> np.ndarray:
        """The advice (S, :data:`ADVICE_SIZE`) at every step of episode ``row``: one call
        per attempt, not per step."""
        steps = np.arange(self.traces.cal.shape[1])
        stop, wait = self.advice.regressed(steps, self.traces.cal[row], self.traces.times[row])
        ready = self.traces.ready[row].astype(np.float64)
        return np.stack([ready * (stop - wait), ready * stop / STOP_COST_UNIT], axis=1)

    def _follow(self, info: dict, new_attempt: bool) -> None:
        if new_attempt:
            row = self.where.get(info["episode_id"])
            if row is None:
                raise ValueError(
                    f"episode {info['episode_id']!r} has no belief trace: the traces given hold "
                    f"{len(self.where)} episodes; give the beliefs of every episode the "
                    "environment replays"
                )
            self._row, self._k = row, 0
            if self.advice is not None:
                self._advised = self._advise(self._row)
        else:
            self._k += 1
        self._phase = info.get("phase", self._phase)

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self._follow(info, True)
        return self._obs(obs), info

    def abort_verdict(self) -> int:
        """The environment's action of the abort procedure of the lower expected cost under
        the calibrated belief now ("not mounted" or "jammed")."""
        belief = self.traces.cal[self._row, min(self._k, self.traces.last[self._row])]
        return verdict_action((NOT_MOUNTED, JAMMED)[int(np.argmin(belief @ self._abort))])

    def step(self, action):
        if not self.action_space.contains(action):  # with halt any other value aborted
            raise ValueError(
                f"action {action!r} is not in the action space {self.action_space} "
                f"({'wait or abort' if self.halt else 'wait or a verdict'})"
            )
        action = int(action)
        if self.mask and action != 0 and not self.action_masks()[action]:
            action = 0
        if self.halt and action:
            action = self.abort_verdict()
        total, n = 0.0, 0
        while True:
            obs, reward, terminated, truncated, info = self.env.step(action)
            total, n = total + float(reward), n + 1
            info["belief_step"] = self._k  # the step this action was taken at
            # the pin's last step shows where it ended, not a next attempt's start
            self._follow(info, info["attempt_ended"] and not terminated)
            if action != 0 or n >= self.repeat or terminated or truncated or info["attempt_ended"]:
                return self._obs(obs), total, terminated, truncated, info
            if self.jams_first and self.env.unwrapped.at_end:  # its one chance to abort otherwise
                return self._obs(obs), total, terminated, truncated, info

    def action_masks(self) -> np.ndarray:
        """Aborts only from the first contact on, "mounted" never (MaskablePPO's hook).

        An accepted attempt runs to its end, so "mounted" before the last sample costs
        what waiting to the end (an accept) costs: masking it leaves the agent one way to
        accept and no early commitment to collapse onto.
        """
        masks = self.env.unwrapped.action_masks()
        masks[1] = False
        if self.jams_first and not self.env.unwrapped.at_end:
            masks[2] = False
            if self.halt and self.abort_verdict() != verdict_action(JAMMED):
                masks[3] = False
        if self.halt:
            return np.array([True, masks[2] or masks[3]])
        return masks


def make_line_env(
    episodes: Dataset,
    traces: TraceArrays,
    scale: float,
    mask: bool,
    repeat: int = 1,
    halt: bool = False,
    advice: LeastSquaresStopping | None = None,
    jams_first: bool = False,
) -> gym.Env:
    """A pin-level replay of ``episodes`` (all of them), seen through the belief trajectory."""
    env = CollarScrewLineEnv(dataset=episodes, split="all", stride=STRIDE, window=STRIDE,
                             channels="ft", reward_scale=scale)  # fmt: skip
    return BeliefTrajectory(env, traces, mask, repeat, halt, advice, jams_first)


class SelectOnValidation(BaseCallback):
    """Every ``eval_freq`` environment steps and at the end, play the validation pins with
    the deterministic policy and keep the model of the lowest expected pin cost (SB3's
    ``EvalCallback``, on fixed pins with the retries integrated out as the benchmark scores
    them, so evaluations compare without a draw's noise).

    :param evaluate: a model -> its mean pin cost and its first attempts' abort rate on the
        validation set (:func:`expected_agent_cost`).
    :param eval_freq: environment steps between evaluations.
    :param path: where the best model is saved.
    :param progress: receives a line per evaluation.
    """

    def __init__(
        self,
        evaluate: Callable[[BaseAlgorithm], tuple[float, float]],
        eval_freq: int,
        path: Path,
        progress: Callable[[str], None] = print,
    ) -> None:
        super().__init__()
        self.evaluate, self.eval_freq, self.say = evaluate, eval_freq, progress
        self.path = Path(path)
        self.history: list[dict] = []
        self.best = math.inf
        self._due = eval_freq

    def _on_step(self) -> bool:
        if self.num_timesteps >= self._due:
            self._due += self.eval_freq
            self._evaluate()
        return True

    def _on_training_end(self) -> None:
        if not self.history or self.history[-1]["step"] != self.num_timesteps:
            self._evaluate()

    def _evaluate(self) -> None:
        cost, first_abort_rate = self.evaluate(self.model)
        step = int(self.num_timesteps)
        self.history.append({"step": step, "mean_cost": cost, "first_abort_rate": first_abort_rate})
        if cost < self.best:
            self.best = cost
            save_model(self.model, self.path)
        self.say(
            f"    validation at {self.num_timesteps} steps: mean pin cost {cost:.3f} "
            f"(best {self.best:.3f})"
        )


def fit_advice(traces: TraceArrays) -> LeastSquaresStopping:
    """The least-squares rule of the pin level fitted on ``traces``, as the benchmark fits it
    (:func:`~agents.stopping.fit_rules`): the advice of the ``"trajectory+lsmc"`` observation."""
    return fit_rules(traces, Formulation("pin")).rules["lsmc"]


def load_advice(folder: str | Path) -> LeastSquaresStopping | None:
    """The advice a run saved (:data:`ADVICE_FILE`), or None when its observation reads none.

    :param folder: the run's folder.
    :raises FileNotFoundError: naming the file when the run's observation reads advice
        (``rl.json``) and the file is missing.
    :raises ValueError: naming the file when it is not an advice (truncated, damaged).
    """
    path = Path(folder) / ADVICE_FILE
    if not path.is_file():
        if RLConfig.load(folder).observation == "trajectory+lsmc":
            raise FileNotFoundError(
                f"{path}: missing; the run's 'trajectory+lsmc' observation reads the advice "
                "train() saved there: train the agent again"
            )
        return None
    try:
        with np.load(path) as saved:
            return LeastSquaresStopping(
                Formulation("pin", retry_value=float(saved["retry_value"])),
                saved["stop_coef"],
                saved["wait_coef"],
            )
    except Exception as error:  # noqa: BLE001 - a damaged npz fails in many ways (BadZipFile...)
        raise ValueError(
            f"{path}: not a saved advice ({type(error).__name__}: {error}); expected the "
            "arrays stop_coef, wait_coef and retry_value: train the agent again"
        ) from None


def _advice(config: RLConfig, advice: LeastSquaresStopping | None) -> LeastSquaresStopping | None:
    """The advice the run's observation reads (None for ``"trajectory"``)."""
    if config.observation != "trajectory+lsmc":
        return None
    if advice is None:
        raise ValueError(
            "the 'trajectory+lsmc' observation reads the least-squares rule the agent was "
            "trained with: pass it as advice (load_advice(the run's folder))"
        )
    return advice


def train(
    config: RLConfig,
    episodes: Dataset,
    traces: TraceArrays,
    out: str | Path,
    progress: Callable[[str], None] = print,
    advice: LeastSquaresStopping | None = None,
) -> BaseAlgorithm:
    """Train one agent; write ``rl.json``, ``episodes.json`` (the ids of the episodes it
    learned on, the validation pins left out), ``model.zip``, ``tensorboard/``, ``learning_curve.png``,
    ``monitor_<i>.monitor.csv`` (each copy's pins), with ``eval_freq`` also ``last_model.zip``
    and ``validation.json`` (the held-out pins' ids and costs), and, for the ``"trajectory+lsmc"``
    observation, ``advice.npz`` (its rule: :func:`load_advice`).

    :param config: the run (``env_id`` ``"CollarScrewLine-v0"``: see :func:`line_config`).
    :param episodes: the episodes replayed; ``traces``: their beliefs.
    :param out: the run's folder.
    :param progress: receives a line.
    :param advice: the ``"trajectory+lsmc"`` observation's rule (None: :func:`fit_advice`
        on the fitting part of ``traces``, the validation pins left out); saved as
        :data:`ADVICE_FILE`: play the agent with it (:func:`load_advice`, :func:`agent_decisions`).
    """
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    if config.env_id != "CollarScrewLine-v0" or (config.stride, config.window) != (STRIDE, STRIDE):
        raise ValueError(
            f"agents.rl_line trains on CollarScrewLine-v0 with stride and window {STRIDE}, "
            f"not {config.env_id} with {config.stride} and {config.window}"
        )
    out = Path(out)
    refuse_earlier_run(out)
    out.mkdir(parents=True, exist_ok=True)
    mask = config.algo == "dqn"
    env_seed = config.resolved().env_seed
    callbacks: list[BaseCallback] = []
    fitting_traces = traces
    if config.eval_freq:
        try:  # the same stratified split as the dataset's train/test split, seeded by the run
            episodes, held = episodes.train_test_split(config.seed, config.validation_fraction)
        except ValueError as why:
            raise ValueError(
                f"validation_fraction {config.validation_fraction} of {len(episodes)} episodes "
                f"holds no pin out of every class ({why}): give more episodes, a larger "
                "fraction, or eval_freq 0"
            ) from why
        held_ids = {e.id for e in held}
        rows = [i for i, eid in enumerate(traces.ids) if eid in held_ids]
        held_traces = traces.subset(rows)
        fitting_traces = traces.subset(
            [i for i, eid in enumerate(traces.ids) if eid not in held_ids]
        )

        def evaluate(model: BaseAlgorithm) -> tuple[float, float]:
            return expected_agent_cost(model, list(held), held_traces, list(episodes),
                                       config=config, advice=advice)  # fmt: skip

        callbacks.append(
            SelectOnValidation(evaluate, config.eval_freq, out / "best_model.zip", progress)
        )
    if config.observation != "trajectory+lsmc":
        advice = None
    elif advice is None:
        advice = fit_advice(fitting_traces)
    if advice is not None:
        np.savez(out / ADVICE_FILE, stop_coef=advice.stop_coef, wait_coef=advice.wait_coef,
                 retry_value=advice.formulation.retry_value)  # fmt: skip

    def one(i: int):
        def make():
            env = Monitor(make_line_env(episodes, traces, config.reward_scale, mask,
                                        config.action_repeat, config.actions == "halt", advice,
                                        config.jams_first),
                          str(out / f"monitor_{i}"))  # fmt: skip
            env.reset(seed=env_seed + i)
            return env

        return make

    venv = DummyVecEnv([one(i) for i in range(config.n_envs)])
    progress(
        f"  RL: {config.algo} seed {config.seed}, {config.total_timesteps} steps, {config.n_envs} envs"
    )
    with torch_threads(1):  # small networks: one thread is faster
        model = learn(config, venv, out, callbacks=callbacks, episodes=episodes.ids,
                      dataset=episodes.root)  # fmt: skip
        if callbacks:  # the selected model is the run's model; the last one stays beside it
            select = callbacks[0]
            (out / "model.zip").replace(out / "last_model.zip")
            select.path.replace(out / "model.zip")
            model = type(model).load(out / "model.zip", device="cpu")
            (out / "validation.json").write_text(json.dumps(
                {"pins": len(held), "ids": [e.id for e in held], "history": select.history,
                 "best_mean_cost": select.best},
                indent=2))  # fmt: skip
            progress(f"  RL: kept the model of validation cost {select.best:.3f}")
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
        lines = f.read_text().splitlines()[2:]  # after Monitor's JSON line and column names
        if lines:  # a copy that finished no pin logged none
            rows.append(np.genfromtxt(lines, delimiter=",", ndmin=2))
    fig, ax = plt.subplots(figsize=(6.5, 4))
    if rows:
        data = np.concatenate(rows)
        data = data[np.argsort(data[:, 2])]
        steps = np.cumsum(data[:, 1])
        window = max(1, len(data) // 30)
        smooth = np.convolve(data[:, 0], np.ones(window) / window, mode="valid")
        ax.plot(steps[window - 1 :], smooth / config.reward_scale, label="training pins")
    if (folder / "validation.json").is_file():
        history = json.loads((folder / "validation.json").read_text())["history"]
        ax.plot([h["step"] for h in history], [-h["mean_cost"] for h in history], "o-",
                label="validation pins, deterministic")  # fmt: skip
        ax.legend()
    ax.set_xlabel("environment steps")
    ax.set_ylabel("pin return (minus cost), running mean")
    ax.set_title(f"{config.algo}, seed {config.seed}")
    fig.tight_layout()
    path = folder / "learning_curve.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def train_agents(
    traces: TraceArrays,
    episodes,
    config,
    out: Path,
    progress=print,
    processes: int | None = None,
) -> dict[str, tuple[BaseAlgorithm, RLConfig, LeastSquaresStopping | None]]:
    """The benchmark's agents, each with its run: MaskablePPO for each seed of
    ``config.rl_seeds`` (wait / abort, :data:`LINE_DEFAULTS`), and DQN for the first when
    ``config.dqn``; trained side by side (:func:`~agents.common.forks.side_by_side`), each
    the model its run's folder holds.

    :param traces: the held-out beliefs of ``episodes`` (out-of-fold for fitting episodes).
    :param episodes: the episodes the agents play (the benchmark's decision episodes).
    :param processes: agents trained at once (None: one per core this process may use).
    :return: by agent name, its model, its run and its advice (:func:`load_advice`).
    """
    episodes = Dataset(list(episodes))
    runs = {f"rl_ppo_s{seed}": (line_config(total_timesteps=config.rl_timesteps, seed=seed),
                                f"ppo_s{seed}") for seed in config.rl_seeds}  # fmt: skip
    # the environment's four actions: with wait / abort DQN was no better on its validation pins
    if config.dqn:
        first = config.rl_seeds[0]
        runs[f"rl_dqn_s{first}"] = (line_config(algo="dqn", actions="verdict",
                                                total_timesteps=config.rl_timesteps, seed=first),
                                    f"dqn_s{first}")  # fmt: skip

    def job(run: RLConfig, folder: str) -> Callable[[], None]:
        def one() -> None:  # side by side, each line says whose it is
            train(run, episodes, traces, out / folder,
                  lambda line: progress(f"  [{folder}] {line.strip()}"))  # fmt: skip

        return one

    side_by_side({name: job(run, folder) for name, (run, folder) in runs.items()}, processes)
    return {
        name: (load(out / folder)[0], run, load_advice(out / folder))
        for name, (run, folder) in runs.items()
    }


def expected_agent_cost(
    model,
    episodes,
    traces: TraceArrays,
    fitting=(),
    n_envs: int = 64,
    *,
    config: RLConfig,
    advice: LeastSquaresStopping | None = None,
) -> tuple[float, float]:
    """The agent's mean pin cost on ``episodes``, its retries integrated out as the
    benchmark scores them (:func:`agent_decisions`, then
    :func:`~agents.scoring.pin_expectation`), and its first attempts' abort rate:
    the validation's figures.

    :param episodes: the set's episodes, ``traces`` their beliefs; the other parameters as
        :func:`agent_decisions`'s.
    """
    steps, verdicts = agent_decisions(
        model, episodes, traces, fitting, n_envs, config=config, advice=advice
    )
    expected = pin_expectation(traces, steps, verdicts, Formulation("pin"))
    return float(expected.costs.mean()), float(np.mean(verdicts[0] != MOUNTED))


def agent_decisions(
    model,
    episodes,
    traces: TraceArrays,
    fitting=(),
    n_envs: int = 64,
    *,
    config: RLConfig,
    advice: LeastSquaresStopping | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Each episode's decision as a pin's attempt ``k``, for every ``k < max_aborts``: the
    agent reads the aborts so far, so it may decide a retry otherwise than a first attempt
    (what :meth:`~agents.stopping.Formulation.expected_pins` needs to integrate the retries
    out).

    Attempt ``k`` of an episode is reached by a pin that starts with ``k`` attempts the
    agent aborts at those indices (found by the plays before; the agent is deterministic
    and its observation of an attempt depends only on the episode and the aborts so far,
    checked: a prefix that is not aborted again raises) and then retries the episode; a
    first play repeats each episode, reaching its later indices where it aborts itself.
    Where no pin can reach an index (the agent aborts nothing at the index before) the
    previous index's decisions stand in: the expectation gives them weight 0.

    :param episodes: the set's episodes (pin ``i`` starts with episode ``i``), ``traces``
        their beliefs.
    :param fitting: episodes added to the replayed dataset (its split gives the environment
        its normalisation, which the belief observation does not read).
    :param n_envs: environments played side by side, all acting in one batched forward per
        step.
    :param config: the agent's run, for its action repeat, actions and observation (a
        four-action agent played with a two-action run's environment would not fit it).
    :param advice: the rule the agent was trained with, for the ``"trajectory+lsmc"``
        observation.
    :return: (max_aborts, N) decision steps and verdicts, row ``k`` for attempt ``k``.
    """
    play = _player(model, episodes, traces, fitting, n_envs, config, advice)
    k_max = DEFAULT_LINE_COSTS.max_aborts
    n = len(traces)
    steps = np.zeros((k_max, n), np.int64)
    verdicts = np.zeros((k_max, n), np.int64)
    known = np.zeros((k_max, n), bool)
    prefix: list[int] = []  # episodes aborted at indices 0, 1, ...
    for k in range(k_max):
        if k:
            aborted = np.flatnonzero(verdicts[k - 1] != MOUNTED)
            if not len(aborted):
                steps[k:], verdicts[k:] = steps[k - 1], verdicts[k - 1]
                break
            prefix.append(int(aborted[np.argmin(steps[k - 1, aborted])]))  # the soonest abort
        todo = np.flatnonzero(~known[k])
        sequences = [prefix + [int(i)] * (k_max - k) for i in todo]
        decided, _ = play([(traces.ids[q[0]], [traces.ids[j] for j in q[1:]]) for q in sequences])
        for q, attempts in zip(sequences, decided, strict=True):
            for j, attempt in enumerate(attempts):
                if j < k:
                    if attempt["verdict"] == MOUNTED:
                        raise RuntimeError(
                            f"the agent accepted attempt {j} ({traces.ids[q[j]]}) of a pin, "
                            "which it aborted at that index before: it does not decide "
                            "deterministically on the attempt and the aborts so far"
                        )
                    continue
                known[j, q[j]] = True
                steps[j, q[j]], verdicts[j, q[j]] = attempt["step"], attempt["verdict"]
    return steps, verdicts


def _player(model, episodes, traces, fitting, n_envs, config, advice):
    """``pins -> run_pins(...)`` for ``model`` on ``episodes`` (see :func:`agent_decisions`)."""
    from agents.batched import run_pins

    data = Dataset(list(fitting) + list(episodes))
    advice = _advice(config, advice)
    envs = [
        make_line_env(data, traces, 1.0, True, config.action_repeat, config.actions == "halt",
                      advice, config.jams_first)
        for _ in range(min(n_envs, len(traces)))
    ]  # fmt: skip

    # DQN takes no masks: its wrapper (mask=True) turns masked verdicts into waits
    masked = "action_masks" in inspect.signature(model.predict).parameters

    def act(obs: np.ndarray, masks: np.ndarray) -> np.ndarray:
        extra = {"action_masks": masks} if masked else {}
        actions, _ = model.predict(obs, deterministic=True, **extra)
        return np.asarray(actions)

    return lambda pins: run_pins(envs, pins, act)
