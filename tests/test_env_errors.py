"""CollarScrew-v0's answers to bad use: each a clear error."""

from __future__ import annotations

import re
import warnings

import gymnasium as gym
import numpy as np
import pytest

from collar_gym.data import DataError, Dataset
from collar_gym.envs.collar_screw import CollarScrewEnv
from tests.conftest import make_episode


@pytest.mark.parametrize(
    "action",
    [4, -1, 1.5, "wait", np.array([1]), np.float32(0.0), None, float("nan"), np.float64("nan")],
)
def test_invalid_action(small_dataset, action):
    env = CollarScrewEnv(dataset=small_dataset)
    env.reset(seed=0)
    with pytest.raises(
        ValueError, match=r"invalid action .*expected an integer in \[0, 4\): 0 wait"
    ):
        env.step(action)


def test_numpy_integer_actions_are_accepted(small_dataset):
    env = CollarScrewEnv(dataset=small_dataset)
    env.reset(seed=0)
    env.step(np.int64(0))
    env.step(np.array(0, dtype=np.int32))
    assert env.step(np.uint8(3))[2]


def test_step_after_the_episode_ended(small_dataset):
    env = CollarScrewEnv(dataset=small_dataset)
    with pytest.raises(RuntimeError, match="call reset"):
        env.step(0)
    env.reset(seed=0)
    env.step(1)
    with pytest.raises(RuntimeError, match=r"no episode is running .*call reset\(\) first"):
        env.step(0)
    env.reset()
    env.step(0)  # a reset starts over


def test_dataset_missing_a_configured_channel(small_dataset):
    with pytest.raises(DataError, match=r"episode x\d+ has no channel\(s\) \['rotz'\]"):
        CollarScrewEnv(dataset=small_dataset.select_channels("ft"), channels="ft+rot")


def test_unknown_channel_name(small_dataset):
    with pytest.raises(ValueError, match="channels \\['torque'\\] are not in the data"):
        CollarScrewEnv(dataset=small_dataset, channels=["fx", "torque"])


def test_empty_dataset_and_unsplittable_split():
    with pytest.raises(ValueError, match="the dataset has no episodes"):
        CollarScrewEnv(dataset=Dataset([]))
    tiny = Dataset([make_episode("x1", "mounted", 30), make_episode("x2", "jammed", 30)])
    with pytest.raises(
        ValueError, match=r"cannot take the 'train' split of the dataset \(2 episodes"
    ):
        CollarScrewEnv(dataset=tiny)
    # replaying all of it still needs the training split, for the statistics: said so
    with pytest.raises(
        ValueError, match=r"statistics come from the 'train' split .*\(split='all' here\)"
    ):
        CollarScrewEnv(dataset=tiny, split="all")


def test_unknown_split_source_and_sizes(small_dataset):
    with pytest.raises(ValueError, match="unknown split 'validation'"):
        CollarScrewEnv(dataset=small_dataset, split="validation")
    with pytest.raises(ValueError, match="unknown source 'live'"):
        CollarScrewEnv(dataset=small_dataset, source="live")
    with pytest.raises(ValueError, match="window must be a positive integer"):
        CollarScrewEnv(dataset=small_dataset, window=0)
    with pytest.raises(ValueError, match="stride must be a positive integer"):
        CollarScrewEnv(dataset=small_dataset, stride=2.5)
    with pytest.raises(ValueError, match="unknown render_mode 'human'"):
        CollarScrewEnv(dataset=small_dataset, render_mode="human")
    with pytest.raises(ValueError, match="TaskCosts.time_cost must be finite and non-negative"):
        CollarScrewEnv(dataset=small_dataset, time_cost=-1.0)
    with pytest.raises(ValueError, match="TaskCosts.damage_cost must be finite.*got nan"):
        CollarScrewEnv(dataset=small_dataset, damage_cost=float("nan"))


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"window": None}, "window must be a positive integer, got None"),
        ({"window": float("nan")}, "window must be a positive integer, got nan"),
        ({"window": float("inf")}, "window must be a positive integer, got inf"),
        ({"window": True}, "window must be a positive integer, got True"),
        ({"stride": None}, "stride must be a positive integer, got None"),
        ({"channels": 5}, "channels=5: expected a channel group name or a list"),
        ({"channels": b"ft"}, "channels=b'ft': expected a channel group name or a list"),
        ({"dataset": 42}, "dataset=42: expected a folder path, a Dataset or None"),
        ({"costs": "x"}, "costs='x': expected a TaskCosts or None"),
        ({"time_cost": float("inf")}, "TaskCosts.time_cost must be finite"),
    ],
)
def test_arguments_of_the_wrong_kind_are_named(small_dataset, kwargs, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        CollarScrewEnv(**{"dataset": small_dataset, **kwargs})


def test_sim_params_need_the_sim_source(small_dataset):
    from collar_gym.simulation import SimParams

    with pytest.raises(ValueError, match="sim_params=.*with source='sim'"):
        CollarScrewEnv(dataset=small_dataset, sim_params=SimParams())
    with pytest.raises(ValueError, match="sim_params='foo': expected a SimParams"):
        CollarScrewEnv(dataset=small_dataset, source="sim", sim_params="foo")


def test_unknown_episode_option(small_dataset):
    env = CollarScrewEnv(dataset=small_dataset, split="test")
    with pytest.raises(ValueError, match=r"options\['episode'\]='nope'"):
        env.reset(options={"episode": "nope"})
    with pytest.raises(ValueError, match=r"expected an integer position in \[0, 6\)"):
        env.reset(options={"episode": 6})


def test_a_refused_reset_leaves_no_episode_running(small_dataset):
    env = CollarScrewEnv(dataset=small_dataset, split="test")
    env.reset(seed=0)
    env.step(0)
    with pytest.raises(ValueError, match=r"options\['episode'\]"):
        env.reset(options={"episode": "nope"})
    with pytest.raises(RuntimeError, match="call reset"):
        env.step(0)


@pytest.mark.parametrize("choice", [1.7, 1.0, np.float64(2.0), True, np.array([1]), [1]])
def test_a_non_integer_episode_option_is_refused(small_dataset, choice):
    env = CollarScrewEnv(dataset=small_dataset, split="test")
    with pytest.raises(ValueError, match=r"options\['episode'\]=.*expected an integer position"):
        env.reset(options={"episode": choice})


def test_episode_option_none_takes_the_next_episode(small_dataset):
    env = CollarScrewEnv(dataset=small_dataset, split="test")
    _, info = env.reset(seed=3, options={"episode": None})
    again = CollarScrewEnv(dataset=small_dataset, split="test")
    assert again.reset(seed=3)[1]["episode_id"] == info["episode_id"]
    assert env.reset(options={"episode": np.int64(2)})[1]["episode_id"] == env.dataset[2].id


def test_non_finite_samples_name_the_episode(small_dataset):
    broken = make_episode("x9999", "mounted", 40)
    signals = broken.signals.copy()
    signals[7, broken.channels.index("fz")] = np.nan
    broken.signals = signals
    with pytest.raises(DataError, match="episode x9999: sample 7 of channel 'fz' is not finite"):
        CollarScrewEnv(dataset=Dataset([*small_dataset, broken]), split="all")


def test_missing_dataset_folder(tmp_path):
    with pytest.raises((DataError, FileNotFoundError), match="nowhere"):
        gym.make("collar_gym:CollarScrew-v0", dataset=tmp_path / "nowhere")


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"time_cost": "abc"}, "TaskCosts.time_cost must be finite and non-negative (a number, "
                               "not a bool), got 'abc'"),
        ({"time_cost": [1]}, "TaskCosts.time_cost must be finite and non-negative (a number, "
                             "not a bool), got [1]"),
        ({"time_cost": np.array([0.1, 0.2])}, "TaskCosts.time_cost must be finite"),
        ({"time_cost": True}, "TaskCosts.time_cost must be finite and non-negative (a number, "
                              "not a bool), got True"),
        ({"damage_cost": np.True_}, "TaskCosts.damage_cost must be finite"),
        ({"damage_cost": "0.1"}, "TaskCosts.damage_cost must be finite"),
    ],
)  # fmt: skip
def test_cost_arguments_that_are_not_numbers_are_named(small_dataset, kwargs, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        CollarScrewEnv(dataset=small_dataset, **kwargs)


def test_cost_arguments_that_are_numbers_are_taken(small_dataset):
    env = CollarScrewEnv(dataset=small_dataset, time_cost=np.float32(0.25), damage_cost=1)
    assert env.costs.time_cost == 0.25 and type(env.costs.time_cost) is float
    assert env.costs.damage_cost == 1.0 and type(env.costs.damage_cost) is float


@pytest.mark.parametrize("options", [{"epsiode": 3}, {"episode": 0, "seed": 1}, {"retries": []}])
def test_unknown_reset_options_are_refused(small_dataset, options):
    env = CollarScrewEnv(dataset=small_dataset, split="test")
    env.reset(seed=0)
    unknown = next(k for k in options if k != "episode")
    with pytest.raises(
        ValueError,
        match=rf"unknown reset option\(s\) '{unknown}': the accepted ones are 'episode'$",
    ):
        env.reset(options=options)
    with pytest.raises(RuntimeError, match="call reset"):  # refused: no episode runs
        env.step(0)
    assert env.reset(options={})[1]["episode_id"] in env.dataset.ids  # an empty dict is none


def test_reset_options_must_be_a_dict(small_dataset):
    env = CollarScrewEnv(dataset=small_dataset, split="test")
    with pytest.raises(
        ValueError, match=r"options=\['episode'\]: expected a dict \(keys 'episode'"
    ):
        env.reset(options=["episode"])


def test_accessors_before_the_first_reset_say_so(small_dataset):
    env = CollarScrewEnv(dataset=small_dataset, render_mode="rgb_array")
    reads = {
        "at_end": lambda: env.at_end,
        "in_contact": lambda: env.in_contact,
        "played_episode()": env.played_episode,
        "render()": env.render,
    }
    for name, read in reads.items():
        with pytest.raises(
            RuntimeError,
            match=rf"^{re.escape(name)} needs an episode and none has started: call reset\(\)",
        ):
            read()
    assert env.episode is None  # documented: None until an episode is replayed
    env.reset(seed=0)
    assert env.at_end is False and env.played_episode() is env.episode


def test_a_window_longer_than_every_episode_is_said(small_dataset):
    longest = max(len(e) for e in small_dataset)
    with pytest.warns(UserWarning, match=rf"window={longest + 1} .*longest episode .*\({longest}"):
        CollarScrewEnv(dataset=small_dataset, window=longest + 1)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        CollarScrewEnv(dataset=small_dataset, window=longest)
