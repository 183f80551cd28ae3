"""RL early stopping: a few hundred steps of training, saved, reloaded, acting identically."""

from __future__ import annotations

import json
from dataclasses import fields

import numpy as np
import pytest
import torch
from stable_baselines3 import DQN

from agents import rl
from agents.common import Belief
from agents.evaluation import run_policy
from collar_gym.data import Dataset
from tests.support.agents import STRIDE, WINDOW, LevelScorer, level_dataset, level_env


@pytest.fixture(autouse=True)
def one_thread():
    torch.set_num_threads(1)


def config(**kw) -> rl.RLConfig:
    return rl.RLConfig(
        total_timesteps=256, n_envs=2, stride=STRIDE, window=WINDOW, checkpoint_freq=128, **kw
    )


def parameters(model) -> list[np.ndarray]:
    return [p.detach().numpy().copy() for p in model.policy.parameters()]


def assert_trained_with(model, config: rl.RLConfig) -> None:
    """Every hyperparameter SB3's ``model`` holds is the (resolved) config's."""
    c = config.resolved()
    held = {
        "learning_rate": model.learning_rate,
        "gamma": model.gamma,
        "seed": model.seed,
        "max_grad_norm": model.max_grad_norm,
        "net_arch": model.policy_kwargs["net_arch"],
        "batch_size": model.batch_size,
        "n_envs": model.n_envs,
    }
    if isinstance(model, DQN):
        held |= {
            "buffer_size": model.buffer_size,
            "learning_starts": model.learning_starts,
            "train_freq": model.train_freq.frequency,
            "gradient_steps": model.gradient_steps,
            "tau": model.tau,
            "exploration_fraction": model.exploration_fraction,
            "exploration_initial_eps": model.exploration_initial_eps,
            "exploration_final_eps": model.exploration_final_eps,
            "target_update_interval": model.target_update_interval,
        }
    else:
        held |= {
            "n_steps": model.n_steps,
            "n_epochs": model.n_epochs,
            "gae_lambda": model.gae_lambda,
            "clip_range": model.clip_range(1.0),
            "ent_coef": model.ent_coef,
            "vf_coef": model.vf_coef,
        }
    assert held == {name: getattr(c, name) for name in held}


def test_a_saved_config_round_trips_with_every_value_resolved(tmp_path):
    cfg = rl.RLConfig(algo="dqn", observation="window", total_timesteps=400, n_envs=3,
                      net_arch=[8], exploration_final_eps=0.1, env_seed=7)  # fmt: skip
    path = cfg.save(tmp_path)
    saved = json.loads(path.read_text())
    assert path.name == "rl.json" and set(saved) == {f.name for f in fields(rl.RLConfig)}
    assert saved["learning_starts"] == 100 and saved["batch_size"] == 32  # derived, then saved
    assert saved["actions"] == "verdict" and saved["max_grad_norm"] == 10.0
    assert rl.RLConfig.load(tmp_path) == cfg.resolved() == cfg.resolved().resolved()
    ppo = rl.RLConfig(total_timesteps=100, n_envs=2).resolved()
    assert (ppo.n_steps, ppo.batch_size, ppo.max_grad_norm, ppo.env_seed) == (50, 100, 0.5, 0)
    path.write_text(json.dumps(saved | {"n_step": 5}))
    with pytest.raises(ValueError, match=r"rl\.json: unknown fields \['n_step'\]"):
        rl.RLConfig.load(tmp_path)
    path.write_text(json.dumps(saved | {"algo": "a2c"}))
    with pytest.raises(ValueError, match=r"rl\.json: unknown algorithm 'a2c'"):
        rl.RLConfig.load(tmp_path)
    with pytest.raises(FileNotFoundError, match="no rl.json"):
        rl.RLConfig.load(tmp_path / "nowhere")
    path.write_text("[1, 2]")
    with pytest.raises(ValueError, match=r"rl\.json: a JSON list; expected an object"):
        rl.RLConfig.load(tmp_path)


def test_ppo_on_belief_trains_saves_reloads_and_acts_identically(tmp_path):
    data, belief = level_dataset(), Belief(LevelScorer)
    model = rl.train(data, config(), tmp_path / "a", belief=belief, progress_bar=False)
    assert (tmp_path / "a" / "model.zip").is_file() and (tmp_path / "a" / "rl.json").is_file()
    assert list((tmp_path / "a" / "checkpoints").glob("ppo_*_steps.zip"))
    assert list((tmp_path / "a" / "tensorboard").rglob("events.out.tfevents.*"))
    loaded, cfg = rl.load(tmp_path / "a")
    assert cfg == config().resolved()
    assert_trained_with(model, cfg)
    assert_trained_with(loaded, cfg)
    for p, q in zip(parameters(model), parameters(loaded), strict=True):
        np.testing.assert_array_equal(p, q)
    env = level_env(data)
    first = run_policy(env, rl.RLPolicy(model, cfg, belief=belief))
    again = run_policy(env, rl.RLPolicy(loaded, cfg, belief=belief))
    assert [(r.verdict, r.decision_time) for r in first] == [
        (r.verdict, r.decision_time) for r in again
    ]
    # a checkpoint loads its own weights, with the run's rl.json from the folder above
    checkpoint = sorted((tmp_path / "a" / "checkpoints").glob("ppo_*_steps.zip"))[0]
    early, early_cfg = rl.load(checkpoint)
    assert early_cfg == cfg and early.num_timesteps < model.num_timesteps
    assert any(not np.array_equal(p, q)
               for p, q in zip(parameters(early), parameters(model), strict=True))  # fmt: skip
    with pytest.raises(ValueError, match="an agent of CollarScrew-v0; expected one trained on "
                                         "CollarScrewLine-v0"):  # fmt: skip
        rl.load(tmp_path / "a", env_id="CollarScrewLine-v0")
    (tmp_path / "a" / "model.zip").rename(tmp_path / "a" / "gone.zip")
    with pytest.raises(FileNotFoundError, match=r"a/model\.zip: no such model file"):
        rl.load(tmp_path / "a")
    # the same seed trains the same weights
    twin = rl.train(data, config(), tmp_path / "b", belief=Belief(LevelScorer), progress_bar=False)
    for p, q in zip(parameters(model), parameters(twin), strict=True):
        np.testing.assert_array_equal(p, q)


def test_dqn_on_the_raw_window(tmp_path):
    data = level_dataset()
    model = rl.train(data, config(algo="dqn", observation="window"), tmp_path, progress_bar=False)
    loaded, cfg = rl.load(tmp_path / "model.zip")
    assert cfg == config(algo="dqn", observation="window").resolved()
    assert_trained_with(model, cfg)
    assert_trained_with(loaded, cfg)
    env = level_env(data)
    obs, _ = env.reset(seed=0)
    policy = rl.RLPolicy(loaded, cfg)
    for _ in range(10):
        expected, _ = model.predict(obs, deterministic=True)
        action, _ = policy.predict(obs)
        assert action == int(expected)
        obs, _, terminated, _, _ = env.step(action)
        if terminated:
            obs, _ = env.reset()
    shorter = {**obs, "signals": obs["signals"][1:]}
    with pytest.raises(ValueError, match=rf"windows of {WINDOW} samples .*shows {WINDOW - 1} of"):
        policy.predict(shorter)


def test_bad_configuration_is_refused():
    with pytest.raises(ValueError, match="unknown algorithm"):
        rl.RLConfig(algo="a2c")
    with pytest.raises(ValueError, match="stride"):
        rl.RLConfig(stride=100, window=64)
    with pytest.raises(ValueError, match="'maskable_ppo' for CollarScrew-v0"):
        rl.RLConfig(algo="maskable_ppo")
    with pytest.raises(ValueError, match="reward_scale 0.25: CollarScrew-v0"):
        rl.RLConfig(reward_scale=0.25)
    with pytest.raises(ValueError, match="action_repeat 4, eval_freq 0: CollarScrew-v0"):
        rl.RLConfig(action_repeat=4)
    with pytest.raises(ValueError, match="action_repeat must be at least 1, got 0"):
        rl.RLConfig(env_id="CollarScrewLine-v0", algo="dqn", observation="trajectory",
                    action_repeat=0)  # fmt: skip
    with pytest.raises(ValueError, match=r"validation_fraction must be a number in \(0, 1\)"):
        rl.RLConfig(validation_fraction=1.0)
    with pytest.raises(ValueError, match="belief"):
        rl.make_env(level_dataset(), config(), belief=None)


def test_replay_subset_draws_only_its_episodes_in_a_seeded_order():
    from agents.common.wrappers import ReplaySubset

    env = level_env()
    ids = ["e001", "e005", "e009"]
    wrapped = ReplaySubset(env, ids)
    first = [wrapped.reset(seed=3 if i == 0 else None)[1]["episode_id"] for i in range(6)]
    again = [wrapped.reset(seed=3 if i == 0 else None)[1]["episode_id"] for i in range(6)]
    assert first == again and sorted(first[:3]) == ids and sorted(first[3:]) == ids
    assert wrapped.reset(options={"episode": "e000"})[1]["episode_id"] == "e000"
    with pytest.raises(ValueError, match="not in the environment"):
        ReplaySubset(env, ["nope"])


def test_halting_commits_the_bayes_verdict_only_on_evidence():
    jam_leaning = np.array([0.55, 0.05, 0.40])  # top class mounted, least expected cost "jammed"
    assert rl.halt_action(0, jam_leaning, ready=True) == 0
    assert rl.halt_action(1, jam_leaning, ready=False) == 0
    assert rl.halt_action(1, jam_leaning, ready=True) == 3
    assert rl.halt_action(1, np.array([0.99, 0.005, 0.005]), ready=True) == 1


@pytest.mark.parametrize("action", [float("nan"), 2, 0.5, np.array([1])])
def test_halting_refuses_an_action_outside_its_two(small_dataset, action):
    from collar_gym.envs.collar_screw import CollarScrewEnv

    halting = rl.HaltingActions(CollarScrewEnv(dataset=small_dataset))
    with pytest.raises(ValueError, match=r"invalid action .*expected 0 \(wait\) or 1 \(commit\)"):
        halting.action(action)


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("gamma", 1.5, r"gamma must be a number in \(0, 1\], got 1.5"),
        ("learning_rate", -1, r"learning_rate must be a number in \(0, inf\)"),
        ("learning_rate", float("nan"), "learning_rate must be a number"),
        ("n_epochs", 0, "n_epochs must be at least 1, got 0"),
        ("n_steps", 1, "n_steps must be at least 2"),
        ("batch_size", 0, "batch_size must be at least 2"),
        ("clip_range", -0.2, "clip_range must be a number in"),
        ("gae_lambda", 2, r"gae_lambda must be a number in \[0, 1\]"),
        ("exploration_initial_eps", 3, "exploration_initial_eps must be a number"),
        ("net_arch", [0], "net_arch must be a list of positive integers"),
        ("net_arch", "64", "net_arch must be a list of positive integers"),
        ("seed", 1.5, "seed must be an integer, got 1.5"),
        ("total_timesteps", True, "total_timesteps must be an integer, got True"),
        ("n_envs", "4", "n_envs must be an integer, got '4'"),
        ("jams_first", "no", "jams_first must be true or false, got 'no'"),
        ("wait_bias", float("nan"), "wait_bias must be a number"),
        ("stride", -5, "stride must be at least 1"),
    ],
)
def test_every_hyperparameter_is_checked_by_name(field, value, message, tmp_path):
    with pytest.raises(ValueError, match=message):
        rl.RLConfig(**{field: value})
    saved = json.loads(json.dumps(rl.RLConfig().resolved().__dict__))
    (tmp_path / "rl.json").write_text(json.dumps({**saved, field: value}))
    with pytest.raises(ValueError, match=message):  # a hand-edited rl.json as well
        rl.RLConfig.load(tmp_path)


def test_env_seed_seeds_the_environments_the_model_learns_on():
    from agents.common.rl_config import make_model

    def first_episodes(seeds: int | None = None, **kw) -> list[str]:
        run = config(**kw)
        venv = rl.make_env(level_dataset(), run, belief=Belief(LevelScorer))
        if seeds is None:
            make_model(run, venv)  # SB3 seeds its environments with the model's seed here
        else:  # the reference: environment i seeded seeds + i, no model
            venv.seed(seeds)
        venv.reset()
        ids = [info["episode_id"] for info in venv.reset_infos]
        venv.close()
        return ids

    assert first_episodes(env_seed=7) == first_episodes(7) != first_episodes(0)
    assert first_episodes(env_seed=7, seed=3) == first_episodes(7)
    assert first_episodes() == first_episodes(0) and first_episodes(seed=3) == first_episodes(3)


def test_the_wrappers_keep_the_environments_spec():
    import gymnasium as gym
    from gymnasium.utils.env_checker import check_env

    from agents.common.wrappers import ReplaySubset

    wrapped = rl.HaltingActions(
        rl.BeliefObservation(ReplaySubset(level_env(), ["e001", "e005"]), Belief(LevelScorer))
    )
    check_env(wrapped)  # Gymnasium's checker recreates the environment from its spec
    names = [w.name for w in wrapped.spec.additional_wrappers]
    assert names[-3:] == ["ReplaySubset", "BeliefObservation", "HaltingActions"]
    again = gym.make(wrapped.spec)
    assert again.reset(seed=4)[1]["episode_id"] == wrapped.reset(seed=4)[1]["episode_id"]


def test_a_config_of_numpy_values_saves_as_the_plain_json_it_loads_back(tmp_path):
    # seeds drawn from numpy (np.arange, a Generator) and a tuple of layers are accepted:
    # they save, and the run's saved config equals the config it was given
    cfg = rl.RLConfig(seed=np.int64(3), n_envs=np.int32(2), net_arch=(8, 8),
                      learning_rate=np.float32(0.5), jams_first=np.False_)  # fmt: skip
    cfg.save(tmp_path)
    assert rl.RLConfig.load(tmp_path) == cfg.resolved()
    assert type(cfg.seed) is int and type(cfg.learning_rate) is float and cfg.net_arch == [8, 8]


def test_a_seed_numpy_cannot_take_is_refused_before_the_run_s_folder_is_made(tmp_path):
    with pytest.raises(
        ValueError, match=r"RLConfig\.seed must be at most 4294967295, got 4294967296"
    ):
        config(algo="dqn", observation="window", seed=2**32)
    run = rl.RLConfig(algo="dqn", observation="window", seed=2**32 - 1, total_timesteps=8,
                      n_envs=1, stride=STRIDE, window=WINDOW, checkpoint_freq=0)  # fmt: skip
    rl.train(level_dataset(), run, tmp_path / "run", progress_bar=False)
    assert rl.load(tmp_path / "run")[1].seed == 2**32 - 1


def test_the_belief_trajectory_names_an_episode_it_has_no_trace_of():
    from agents.rl_line import make_line_env
    from agents.trace_arrays import TraceArrays
    from tests.conftest import make_episode

    data = Dataset([make_episode(f"e{i}", o, length=300, seed=i)
                    for i, o in enumerate(["mounted", "jammed"] * 5)])  # fmt: skip
    steps = 40
    traces = TraceArrays(
        ["e0"], np.zeros(1, np.int64), np.full((1, steps, 3), 1 / 3), np.full((1, steps, 3), 1 / 3),
        np.zeros((1, steps)), np.zeros((1, steps), bool), np.array([steps - 1]), np.array([3.0]),
        np.array([np.nan]),
    )  # fmt: skip
    env = make_line_env(data, traces, 1.0, mask=False)
    env.reset(options={"episode": "e0"})
    with pytest.raises(ValueError, match=r"episode 'e1' has no belief trace: the traces given "
                                         r"hold 1 episodes"):  # fmt: skip
        env.reset(options={"episode": "e1"})
