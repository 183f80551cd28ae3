"""Every hyperparameter of an RL run in one config, saved with the run (CleanRL's ``Args``).

:class:`RLConfig` holds what the agent plays (the environment, its stride and window, the
reward scale), what it observes and may do, the seeds, and every hyperparameter of its
algorithm. The few left ``None`` are derived from the run's length or the algorithm
(:meth:`RLConfig.resolved`); a run trains with the resolved config and saves it, so
``rl.json`` lists every value the run used, and ``episodes.json`` (:data:`EPISODES_FILE`)
the ids of the episodes it learned on. :func:`make_model` is the one place a
hyperparameter reaches Stable-Baselines3, :func:`learn` the one training loop, and
:func:`load` reads a saved run back: a ``rl.json`` that lacks a field (written before the
field existed, whose default may not be how that agent was trained) or a ``model.zip``
that cannot be read is an error naming the file.

The episode-level agent (:mod:`agents.rl`) plays ``CollarScrew-v0`` with the defaults
below; the pin-level agents (:mod:`agents.rl_line`) play ``CollarScrewLine-v0`` with
:data:`agents.rl_line.LINE_DEFAULTS`.
"""

from __future__ import annotations

import json
import math
import os
import warnings
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path

import numpy as np
import torch
from stable_baselines3 import DQN, PPO
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.vec_env import VecEnv
from tqdm import TqdmExperimentalWarning

from collar_gym.data.value_checks import SEED_MAX, real_number

#: The algorithms each environment's agents train with.
ALGORITHMS: dict[str, tuple[str, ...]] = {
    "CollarScrew-v0": ("ppo", "dqn"),
    "CollarScrewLine-v0": ("maskable_ppo", "dqn"),
}
#: What each environment's agents observe (see :mod:`agents.rl` and :mod:`agents.rl_line`).
OBSERVATIONS: dict[str, tuple[str, ...]] = {
    "CollarScrew-v0": ("belief", "window"),
    "CollarScrewLine-v0": ("trajectory", "trajectory+lsmc"),
}
#: The run's config, beside ``model.zip``.
CONFIG_FILE = "rl.json"
#: The ids of the episodes a run learned on, beside ``rl.json``: ``{"dataset": its folder
#: or null, "ids": [...]}``, written with it before training starts.
EPISODES_FILE = "episodes.json"


#: Integer fields: the least value, and whether None (derived) is allowed.
_INTEGERS: dict[str, tuple[int, bool]] = {
    "total_timesteps": (1, False), "n_envs": (1, False), "seed": (0, False), "env_seed": (0, True),
    "stride": (1, False), "window": (1, False), "action_repeat": (1, False),
    "checkpoint_freq": (0, False), "eval_freq": (0, False), "n_steps": (2, True),
    "batch_size": (2, True), "n_epochs": (1, False), "buffer_size": (1, False),
    "learning_starts": (0, True), "train_freq": (1, False), "gradient_steps": (1, False),
    "target_update_interval": (1, False),
}  # fmt: skip
#: Real fields: low, high, whether each bound is excluded, and whether None (derived) is allowed.
_REALS: dict[str, tuple[float, float, bool, bool, bool]] = {
    "reward_scale": (0.0, math.inf, True, True, False),
    "validation_fraction": (0.0, 1.0, True, True, False),
    "learning_rate": (0.0, math.inf, True, True, False), "gamma": (0.0, 1.0, True, False, False),
    "max_grad_norm": (0.0, math.inf, True, True, True),
    "gae_lambda": (0.0, 1.0, False, False, False), "clip_range": (0.0, math.inf, True, True, False),
    "ent_coef": (0.0, math.inf, False, True, False), "vf_coef": (0.0, math.inf, False, True, False),
    "wait_bias": (-math.inf, math.inf, True, True, False), "tau": (0.0, 1.0, True, False, False),
    "exploration_fraction": (0.0, 1.0, False, False, False),
    "exploration_initial_eps": (0.0, 1.0, False, False, False),
    "exploration_final_eps": (0.0, 1.0, False, False, False),
}  # fmt: skip


@dataclass
class RLConfig:
    """What to train, on what, and how: every hyperparameter of one run.

    :param env_id: ``"CollarScrew-v0"`` (one attempt) or ``"CollarScrewLine-v0"`` (the pin).
    :param algo: ``"ppo"`` or ``"dqn"`` on ``CollarScrew-v0``; ``"maskable_ppo"`` or
        ``"dqn"`` on ``CollarScrewLine-v0``.
    :param observation: ``"belief"`` or ``"window"`` (``CollarScrew-v0``, see
        :mod:`agents.rl`); ``"trajectory"`` or ``"trajectory+lsmc"`` (``CollarScrewLine-v0``,
        the second with the least-squares rule's advice; see :mod:`agents.rl_line`).
    :param actions: ``"halt"`` (wait / commit the belief's verdict; on ``CollarScrewLine-v0``
        wait / abort with the belief's cheaper abort procedure) or ``"verdict"`` (the
        environment's actions); the ``"window"`` observation, which has no belief, sets
        ``"verdict"``.
    :param total_timesteps: the agent's steps in all (environment steps; on the pin level
        decisions, each covering up to ``action_repeat`` belief steps).
    :param n_envs: vectorised environments.
    :param seed: seeds SB3 and the weights (0 to :data:`SEED_MAX`, what NumPy takes).
    :param env_seed: the first environment's seed (environment ``i`` gets ``env_seed + i``),
        which orders its episodes; None: ``seed``.
    :param stride: samples per environment step (25 = 0.3 s: about 200 steps per minute of recording).
    :param window: samples per observation window (at least ``stride``).
    :param reward_scale: multiplies the reward (``CollarScrewLine-v0`` only; 1 elsewhere).
    :param action_repeat: environment steps one "wait" of the agent covers (``CollarScrewLine-v0``
        only; 1 elsewhere): the agent decides every ``action_repeat`` belief steps, so that
        waiting one decision longer changes the pin's cost enough to be learnt.
    :param jams_first: abort before the recording's last step only as "jammed"
        (``CollarScrewLine-v0`` only; :class:`agents.rl_line.BeliefTrajectory`).
    :param checkpoint_freq: environment steps between checkpoints (0: none).
    :param eval_freq: the agent's steps (as ``total_timesteps``) between evaluations of the deterministic policy on
        held-out validation pins, keeping the best model (``CollarScrewLine-v0`` only; 0:
        none, the last model is kept).
    :param validation_fraction: the fitting episodes held out for those evaluations (the
        stratified part of ``Dataset.train_test_split(seed, validation_fraction)``).
    :param learning_rate: the optimiser's step size.
    :param gamma: discount; close to 1, since the verdict's cost comes at the end.
    :param net_arch: hidden layers of the policy and value (or Q) networks.
    :param max_grad_norm: gradient clipping; None: SB3's default of the algorithm (PPO 0.5,
        DQN 10).
    :param n_steps: PPO's rollout length per environment; None:
        ``total_timesteps // n_envs`` kept within 32 to 256.
    :param batch_size: minibatch size; None: PPO ``min(256, n_steps * n_envs)``, DQN 32.
    :param n_epochs: PPO's passes over each rollout.
    :param gae_lambda: PPO's GAE lambda.
    :param clip_range: PPO's clipping of the probability ratio.
    :param ent_coef: PPO's entropy bonus.
    :param vf_coef: PPO's value-loss weight.
    :param wait_bias: added to PPO's initial "wait" logit (action 0).
    :param buffer_size: DQN's replay buffer.
    :param learning_starts: DQN's steps before learning; None: ``min(1000, total_timesteps // 4)``.
    :param train_freq: DQN's environment steps between updates.
    :param gradient_steps: DQN's gradient steps per update.
    :param target_update_interval: DQN's environment steps between target network updates.
    :param tau: DQN's target update coefficient (1: a copy).
    :param exploration_fraction: DQN's epsilon schedule length (fraction of training).
    :param exploration_initial_eps: DQN's epsilon at the start.
    :param exploration_final_eps: DQN's epsilon at the end of the schedule.
    """

    env_id: str = "CollarScrew-v0"
    algo: str = "ppo"
    observation: str = "belief"
    actions: str = "halt"
    total_timesteps: int = 40_000
    n_envs: int = 4
    seed: int = 0
    env_seed: int | None = None
    stride: int = 25
    window: int = 64
    reward_scale: float = 1.0
    action_repeat: int = 1
    jams_first: bool = False
    checkpoint_freq: int = 10_000
    eval_freq: int = 0
    validation_fraction: float = 0.2
    # shared by the algorithms
    learning_rate: float = 3e-4
    gamma: float = 0.999
    net_arch: list[int] = field(default_factory=lambda: [64, 64])
    max_grad_norm: float | None = None
    # PPO (and MaskablePPO)
    n_steps: int | None = None
    batch_size: int | None = None
    n_epochs: int = 10
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    ent_coef: float = 0.01
    vf_coef: float = 0.5
    wait_bias: float = 0.0
    # DQN
    buffer_size: int = 50_000
    learning_starts: int | None = None
    train_freq: int = 4
    gradient_steps: int = 1
    target_update_interval: int = 1000
    tau: float = 1.0
    exploration_fraction: float = 0.3
    exploration_initial_eps: float = 1.0
    exploration_final_eps: float = 0.02

    def __post_init__(self) -> None:
        self._check_values()
        if self.env_id not in ALGORITHMS:
            raise ValueError(
                f"unknown env_id {self.env_id!r}: expected one of {sorted(ALGORITHMS)}"
            )
        if self.algo not in ALGORITHMS[self.env_id]:
            raise ValueError(
                f"unknown algorithm {self.algo!r} for {self.env_id}: expected one of "
                f"{sorted(ALGORITHMS[self.env_id])}"
            )
        if self.observation not in OBSERVATIONS[self.env_id]:
            raise ValueError(
                f"unknown observation {self.observation!r} for {self.env_id}: expected one of "
                f"{list(OBSERVATIONS[self.env_id])}"
            )
        if self.observation == "window":
            self.actions = "verdict"  # no belief to take a verdict from
        if self.actions not in ("halt", "verdict"):
            raise ValueError(f"unknown actions {self.actions!r}: expected 'halt' or 'verdict'")
        if self.stride > self.window:
            raise ValueError(
                f"stride {self.stride} exceeds window {self.window}: agents would miss samples"
            )
        if self.env_id == "CollarScrew-v0" and (self.action_repeat != 1 or self.eval_freq):
            raise ValueError(
                f"action_repeat {self.action_repeat}, eval_freq {self.eval_freq}: CollarScrew-v0's "
                "agents decide every step (1) and keep their last model (0)"
            )
        if self.env_id == "CollarScrew-v0" and self.jams_first:
            raise ValueError("jams_first: CollarScrew-v0's agents take every verdict (False)")
        if self.env_id == "CollarScrew-v0" and self.reward_scale != 1.0:
            raise ValueError(
                f"reward_scale {self.reward_scale}: CollarScrew-v0 pays its costs unscaled (1)"
            )

    def _check_values(self) -> None:
        """Each field's type and range, named (a hand-edited ``rl.json`` goes through here).

        A numpy scalar or a tuple ``net_arch`` becomes the plain value ``rl.json`` holds, so
        the config saves, and a run's saved config equals the one it was given.
        """
        for name, (low, optional) in _INTEGERS.items():
            value = getattr(self, name)
            if optional and value is None:
                continue
            if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
                raise ValueError(f"RLConfig.{name} must be an integer, got {value!r}")
            if value < low:
                raise ValueError(f"RLConfig.{name} must be at least {low}, got {value!r}")
            setattr(self, name, int(value))
        if self.seed > SEED_MAX:  # else refused by NumPy inside SB3, once the run's folder is made
            raise ValueError(f"RLConfig.seed must be at most {SEED_MAX}, got {self.seed!r}")
        for name, (low, high, low_open, high_open, optional) in _REALS.items():
            value = getattr(self, name)
            if optional and value is None:
                continue
            inside = real_number(value) and (
                (value > low if low_open else value >= low)
                and (value < high if high_open else value <= high)
            )
            if not inside:
                bounds = f"{'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}"
                raise ValueError(f"RLConfig.{name} must be a number in {bounds}, got {value!r}")
            setattr(self, name, float(value))
        if not isinstance(self.jams_first, (bool, np.bool_)):
            raise ValueError(f"RLConfig.jams_first must be true or false, got {self.jams_first!r}")
        self.jams_first = bool(self.jams_first)
        arch = self.net_arch
        if not isinstance(arch, (list, tuple)) or not all(
            isinstance(n, (int, np.integer)) and not isinstance(n, bool) and n >= 1 for n in arch
        ):
            raise ValueError(f"RLConfig.net_arch must be a list of positive integers, got {arch!r}")
        self.net_arch = [int(n) for n in arch]

    @property
    def is_ppo(self) -> bool:
        """Whether the algorithm is PPO or MaskablePPO (else DQN)."""
        return self.algo != "dqn"

    def resolved(self) -> RLConfig:
        """This config with the derived values (the ``None`` ones the algorithm uses) filled in."""
        values: dict = {"env_seed": self.seed if self.env_seed is None else self.env_seed}
        if self.max_grad_norm is None:
            values["max_grad_norm"] = 0.5 if self.is_ppo else 10.0
        if self.is_ppo:
            n_steps = self.n_steps
            if n_steps is None:
                n_steps = max(32, min(256, self.total_timesteps // self.n_envs))
            values["n_steps"] = n_steps
            if self.batch_size is None:
                values["batch_size"] = min(256, n_steps * self.n_envs)
        else:
            if self.batch_size is None:
                values["batch_size"] = 32
            if self.learning_starts is None:
                values["learning_starts"] = min(1000, self.total_timesteps // 4)
        return replace(self, **values)

    def save(self, folder: str | Path) -> Path:
        """Write the resolved config as ``rl.json`` in ``folder``; return its path."""
        path = Path(folder) / CONFIG_FILE
        path.write_text(json.dumps(asdict(self.resolved()), indent=2))
        return path

    @classmethod
    def load(cls, folder: str | Path) -> RLConfig:
        """The config a run saved in ``folder`` (``rl.json``).

        :raises FileNotFoundError: when ``folder`` holds no ``rl.json``.
        :raises ValueError: when it is not a JSON object of :class:`RLConfig`'s fields.
        """
        path = Path(folder) / CONFIG_FILE
        if not path.is_file():
            raise FileNotFoundError(
                f"{path}: no {CONFIG_FILE} next to the model: not a run's folder (agents train-rl, "
                "rl.train and rl_line.train write one)"
            )
        try:
            values = json.loads(path.read_text())
        except json.JSONDecodeError as error:
            raise ValueError(f"{path}: not JSON ({error})") from None
        known = {f.name for f in fields(cls)}
        if not isinstance(values, dict):
            raise ValueError(
                f"{path}: a JSON {type(values).__name__}; expected an object with fields of "
                f"{sorted(known)}"
            )
        if set(values) - known:
            raise ValueError(
                f"{path}: unknown fields {sorted(set(values) - known)}; expected an object with "
                f"fields of {sorted(known)}"
            )
        missing = sorted(known - set(values))
        if missing:
            # a run saves every field: one missing was written before the field existed, and
            # its default today may not be how that agent was trained (before ``actions``,
            # a belief agent had the four actions that "halt" now reads as two)
            raise ValueError(
                f"{path}: no {', '.join(missing)}: written by an earlier collar-gym, before "
                "these fields were saved; train the agent again"
            )
        try:
            return cls(**values)
        except (TypeError, ValueError) as error:
            raise ValueError(f"{path}: {error}") from None


def algorithm_class(algo: str) -> type[BaseAlgorithm]:
    """The SB3 class of ``algo`` (``"ppo"``, ``"maskable_ppo"`` or ``"dqn"``)."""
    if algo == "maskable_ppo":
        from sb3_contrib import MaskablePPO

        return MaskablePPO
    return {"ppo": PPO, "dqn": DQN}[algo]


def make_model(config: RLConfig, env: VecEnv, tensorboard_log: str | None = None) -> BaseAlgorithm:
    """The untrained SB3 model of ``config`` (resolved) on ``env``, on the CPU.

    :param config: the run's config.
    :param env: the vectorised environment it learns on.
    :param tensorboard_log: folder of the TensorBoard logs (None: none).
    """
    c = config.resolved()
    policy = "MultiInputPolicy" if c.observation == "window" else "MlpPolicy"
    common = dict(
        learning_rate=c.learning_rate, gamma=c.gamma, max_grad_norm=c.max_grad_norm, seed=c.seed,
        policy_kwargs={"net_arch": list(c.net_arch)}, tensorboard_log=tensorboard_log,
        device="cpu", verbose=0,
    )  # fmt: skip
    if not c.is_ppo:
        return DQN(
            policy, env, buffer_size=c.buffer_size, learning_starts=c.learning_starts,
            batch_size=c.batch_size, train_freq=c.train_freq, gradient_steps=c.gradient_steps,
            target_update_interval=c.target_update_interval, tau=c.tau,
            exploration_fraction=c.exploration_fraction,
            exploration_initial_eps=c.exploration_initial_eps,
            exploration_final_eps=c.exploration_final_eps, **common,
        )  # fmt: skip
    model = algorithm_class(c.algo)(
        policy, env, n_steps=c.n_steps, batch_size=c.batch_size, n_epochs=c.n_epochs,
        gae_lambda=c.gae_lambda, clip_range=c.clip_range, ent_coef=c.ent_coef, vf_coef=c.vf_coef,
        **common,
    )  # fmt: skip
    if c.wait_bias:
        with torch.no_grad():  # a prior for waiting (see agents.rl)
            model.policy.action_net.bias[0] += c.wait_bias
    # SB3 seeds the environments seed + i when it takes the model's seed; the run's own
    # environment seeds (env_seed + i) are applied at learn's first reset instead
    env.seed(c.env_seed)
    return model


def refuse_earlier_run(out: Path) -> None:
    """Refuse a folder that holds a run already: its files would mix with the new run's
    (its monitor logs in the learning curve, its validation history, its checkpoints).

    :raises FileExistsError: naming the folder's ``rl.json``.
    """
    if (out / CONFIG_FILE).exists():
        raise FileExistsError(
            f"{out / CONFIG_FILE}: the folder holds a run already; give another folder or "
            "delete this one"
        )


def save_model(model: BaseAlgorithm, path: str | Path) -> Path:
    """Save ``model`` as the zip ``path`` through a temporary file renamed into place, so a
    run killed while saving leaves the earlier file (or none), never half a model.

    :param model: the SB3 model.
    :param path: the model file (``model.zip``, ``best_model.zip``).
    :return: ``path`` as a ``Path``.
    """
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        with open(tmp, "wb") as f:
            model.save(f)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


class Checkpoints(BaseCallback):
    """Every ``save_freq`` calls, the model saved as ``{prefix}_{steps}_steps.zip`` (SB3's
    ``CheckpointCallback``'s names) in ``folder`` through :func:`save_model`: SB3's callback
    writes the zip in place, so a run killed while saving left half a model under its name.

    :param save_freq: calls between checkpoints (environment steps over the envs).
    :param folder: the checkpoints' folder (created at the start of training).
    :param prefix: the files' name prefix (the algorithm).
    """

    def __init__(self, save_freq: int, folder: Path, prefix: str) -> None:
        super().__init__()
        self.save_freq, self.folder, self.prefix = save_freq, Path(folder), prefix

    def _init_callback(self) -> None:
        self.folder.mkdir(parents=True, exist_ok=True)

    def _on_step(self) -> bool:
        if self.n_calls % self.save_freq == 0:
            save_model(self.model, self.folder / f"{self.prefix}_{self.num_timesteps}_steps.zip")
        return True


def trained_ids(folder: str | Path) -> list[str] | None:
    """The ids of the episodes a run learned on (its :data:`EPISODES_FILE`), or None for a
    run saved before the file was written.

    :param folder: the run's folder, or a model file of it (:func:`run_folder`).
    :raises ValueError: naming the file when it is not a record of ids.
    """
    path = run_folder(folder) / EPISODES_FILE
    if not path.is_file():
        return None
    try:
        ids = json.loads(path.read_text())["ids"]
        if not (isinstance(ids, list) and all(isinstance(i, str) for i in ids)):
            raise TypeError(f"ids is {type(ids).__name__}, not a list of strings")
    except (ValueError, KeyError, TypeError) as error:
        raise ValueError(
            f"{path}: not a record of episodes ({error!r}); expected "
            '{"dataset": ..., "ids": [...]}'
        ) from None
    return ids


def learn(
    config: RLConfig,
    env: VecEnv,
    out: str | Path,
    progress_bar: bool = False,
    callbacks: Sequence[BaseCallback] = (),
    *,
    episodes: Sequence[str],
    dataset: str | Path | None = None,
) -> BaseAlgorithm:
    """Train ``config``'s model on ``env``; write ``rl.json`` and ``episodes.json`` (first),
    ``model.zip``, ``tensorboard/`` and, every ``checkpoint_freq`` steps, ``checkpoints/``
    into ``out``. The environments are seeded ``env_seed + i`` (resolved: ``seed + i``
    unless given).

    :param config: the run's config.
    :param env: the vectorised environment, built for ``config``.
    :param out: the run's folder (created).
    :param progress_bar: show SB3's progress bar.
    :param callbacks: more SB3 callbacks (e.g. :class:`agents.rl_line.SelectOnValidation`).
    :param episodes: the ids of the episodes ``env`` replays, recorded as :data:`EPISODES_FILE`.
    :param dataset: the folder they were loaded from, recorded with them (None: not known).
    :return: the trained model.
    """
    out = Path(out)
    refuse_earlier_run(out)
    out.mkdir(parents=True, exist_ok=True)
    config.save(out)
    record = {"dataset": None if dataset is None else str(dataset), "ids": list(episodes)}
    (out / EPISODES_FILE).write_text(json.dumps(record, indent=1) + "\n")
    model = make_model(config, env, str(out / "tensorboard"))
    chain = list(callbacks)
    if config.checkpoint_freq:
        chain.append(
            Checkpoints(
                max(1, config.checkpoint_freq // config.n_envs), out / "checkpoints", config.algo
            )
        )
    with warnings.catch_warnings():
        # SB3's bar is tqdm.rich's, which warns on every run that it is experimental
        warnings.simplefilter("ignore", TqdmExperimentalWarning)
        model.learn(
            config.total_timesteps,
            callback=CallbackList(chain),
            progress_bar=progress_bar,
            tb_log_name=config.algo,
        )
    save_model(model, out / "model.zip")
    return model


def run_folder(path: str | Path) -> Path:
    """The folder of a run saved by :func:`learn`, from the folder itself or a model file of
    it (``model.zip``, ``last_model.zip``, a checkpoint in ``checkpoints/``)."""
    path = Path(path)
    folder = path.parent if path.suffix == ".zip" else path
    if folder.name == "checkpoints" and not (folder / CONFIG_FILE).is_file():
        return folder.parent
    return folder


def load(path: str | Path, env_id: str | None = None) -> tuple[BaseAlgorithm, RLConfig]:
    """A run saved by :func:`learn`: its model and config.

    :param path: the run's folder (its ``model.zip``), or a model file of the run: its
        ``model.zip``, ``last_model.zip`` or a checkpoint in ``checkpoints/`` (the config is
        the run's ``rl.json``).
    :param env_id: the environment the caller plays the agent on (None: any).
    :raises FileNotFoundError: naming the model file or ``rl.json`` that is missing.
    :raises ValueError: when the agent was trained on another environment than ``env_id``,
        or naming the file when ``rl.json`` is not a full config (:meth:`RLConfig.load`) or
        the model file cannot be read (truncated, damaged, not a model of its algorithm).
    """
    path = Path(path)
    model_file = path if path.suffix == ".zip" else path / "model.zip"
    folder = run_folder(path)
    config = RLConfig.load(folder)
    if env_id is not None and config.env_id != env_id:
        raise ValueError(
            f"{folder / CONFIG_FILE}: an agent of {config.env_id}; expected one trained on "
            f"{env_id} (agents train-rl trains CollarScrew-v0, the benchmark's rl/ folders "
            "CollarScrewLine-v0)"
        )
    if not model_file.is_file():
        raise FileNotFoundError(f"{model_file}: no such model file (learn() writes model.zip)")
    try:
        model = algorithm_class(config.algo).load(model_file, device="cpu")
    except Exception as error:  # noqa: BLE001 - a damaged zip fails in many ways (AssertionError...)
        raise ValueError(
            f"{model_file}: not a readable {config.algo} model ({type(error).__name__}: {error}); "
            "the file was damaged or its run stopped while writing it: train the agent again"
        ) from None
    return model, config
