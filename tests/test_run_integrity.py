"""What the toolkit writes and reads back: a save that stops midway keeps the earlier file,
a damaged or older file is an error naming it, a run records the episodes it learned on."""

from __future__ import annotations

import json
import os
import warnings

import numpy as np
import pytest
import torch

from agents import rl, rl_line
from agents.common import Belief
from agents.common.rl_config import EPISODES_FILE, save_model
from classifiers.artifacts import Artifact
from collar_gym.data import load_dataset, write_dataset
from collar_gym.preprocessing.pipeline import Pipeline
from collar_gym.simulation import SimParams, cached_dataset
from collar_gym.simulation.dataset import default_key
from tests.conftest import make_episode
from tests.support.agents import STRIDE, WINDOW, LevelScorer, level_dataset
from tests.support.artifacts import small_artifact

#: A short protocol (as tests/test_simulation.py's): episodes in a fraction of a second.
FAST = SimParams(alignment_duration=1.0, backspin_speed=60.0, screw_speed=30.0)


@pytest.fixture(autouse=True)
def one_thread():
    torch.set_num_threads(1)


@pytest.fixture(scope="module")
def belief_run(tmp_path_factory):
    """A briefly trained belief agent on some episodes of the training split, and its data."""
    data = level_dataset()
    ids = data.split("train").ids[::2]
    config = rl.RLConfig(total_timesteps=64, n_envs=2, stride=STRIDE, window=WINDOW,
                         checkpoint_freq=0)  # fmt: skip
    out = tmp_path_factory.mktemp("rl") / "run"
    rl.train(data, config, out, belief=Belief(LevelScorer), episodes=ids, progress_bar=False)
    return out, data, ids


def copy_run(run, tmp_path):
    import shutil

    return shutil.copytree(run, tmp_path / "run")


# -- RL runs -----------------------------------------------------------------------------


def test_a_run_records_the_episodes_it_learned_on(belief_run, tmp_path):
    out, data, ids = belief_run
    record = json.loads((out / EPISODES_FILE).read_text())
    assert record == {"dataset": data.root, "ids": ids}
    # without a subset, the whole training split
    config = rl.RLConfig(algo="dqn", observation="window", total_timesteps=32, n_envs=1,
                         stride=STRIDE, window=WINDOW, checkpoint_freq=0)  # fmt: skip
    rl.train(data, config, tmp_path / "all", progress_bar=False)
    assert json.loads((tmp_path / "all" / EPISODES_FILE).read_text())["ids"] == list(
        data.split("train").ids
    )


@pytest.mark.parametrize("damage", ["truncated", "empty"])
def test_a_damaged_model_file_is_refused_naming_it(belief_run, tmp_path, damage):
    run = copy_run(belief_run[0], tmp_path)
    model = run / "model.zip"
    model.write_bytes(b"" if damage == "empty" else model.read_bytes()[: model.stat().st_size // 2])
    with pytest.raises(ValueError, match=rf"{model}: not a readable ppo model"):
        rl.load(run)


def test_a_config_saved_before_a_field_existed_is_refused_naming_it(belief_run, tmp_path):
    # before "actions" a belief agent had the environment's four actions, which the
    # default "halt" would have played as two
    run = copy_run(belief_run[0], tmp_path)
    saved = json.loads((run / "rl.json").read_text())
    del saved["actions"]
    (run / "rl.json").write_text(json.dumps(saved))
    with pytest.raises(ValueError, match=r"rl\.json: no actions: written by an earlier collar-gym"):
        rl.load(run)


def test_a_model_save_that_stops_midway_keeps_the_earlier_file(belief_run, tmp_path):
    run = copy_run(belief_run[0], tmp_path)
    model, _ = rl.load(run)
    before = (run / "model.zip").read_bytes()

    def full_disk(file) -> None:
        file.write(b"PK\x03\x04 half a zip")
        raise OSError(28, "No space left on device")

    model.save = full_disk
    with pytest.raises(OSError, match="No space left"):
        save_model(model, run / "model.zip")
    assert (run / "model.zip").read_bytes() == before
    assert sorted(p.name for p in run.iterdir() if p.name.startswith(".")) == []


def test_a_damaged_classifier_record_is_refused_naming_it(belief_run, tmp_path):
    run = copy_run(belief_run[0], tmp_path)
    (run / rl.CLASSIFIER_FILE).write_text('{"fingerprint": "ab", "calibration": {"temp')
    with pytest.raises(ValueError, match=rf"{run / rl.CLASSIFIER_FILE}: not a record"):
        rl.recorded_belief(run, LevelScorer)


def test_a_line_run_s_advice_missing_or_damaged_is_refused_naming_it(tmp_path):
    rl_line.line_config().save(tmp_path)  # a "trajectory+lsmc" run, whose advice is gone
    path = tmp_path / rl_line.ADVICE_FILE
    with pytest.raises(FileNotFoundError, match=rf"{path}: missing"):
        rl_line.load_advice(tmp_path)
    np.savez(path, stop_coef=np.zeros(3), wait_coef=np.zeros(3), retry_value=1.5)
    assert rl_line.load_advice(tmp_path).formulation.retry_value == 1.5
    path.write_bytes(path.read_bytes()[:100])
    with pytest.raises(ValueError, match=rf"{path}: not a saved advice"):
        rl_line.load_advice(tmp_path)
    np.savez(path, stop_coef=np.zeros(3))
    with pytest.raises(ValueError, match=rf"{path}: not a saved advice .*wait_coef"):
        rl_line.load_advice(tmp_path)
    (tmp_path / "plain").mkdir()
    rl_line.line_config(observation="trajectory").save(tmp_path / "plain")
    assert rl_line.load_advice(tmp_path / "plain") is None  # its observation reads none


# -- classifier artifacts ----------------------------------------------------------------


@pytest.fixture(scope="module")
def artifact():
    return small_artifact("cnn", epochs=1)


def test_an_artifact_save_that_stops_midway_keeps_the_earlier_artifact(
    artifact, tmp_path, monkeypatch
):
    art, data = artifact
    path = art.save(tmp_path / "a")
    expected = Artifact.load(path).predict_proba(data)
    retrained = Artifact.load(path)
    with torch.no_grad():
        next(retrained.classifier.model_.parameters()).add_(1.0)

    def full_disk(self, where) -> None:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(Pipeline, "save", full_disk)  # after model.pt, before artifact.json
    with pytest.raises(OSError, match="No space left"):
        retrained.save(path)
    monkeypatch.undo()
    np.testing.assert_array_equal(Artifact.load(path).predict_proba(data), expected)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a"]
    # a completed save replaces it whole
    retrained.save(path)
    assert Artifact.load(path).fingerprint() == retrained.fingerprint() != art.fingerprint()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a"]


def test_an_artifact_is_not_saved_over_other_files(artifact, tmp_path):
    art, _ = artifact
    (tmp_path / "a").mkdir()
    (tmp_path / "a" / "notes.txt").write_text("mine")
    with pytest.raises(FileExistsError, match=r"holds \['notes\.txt'\]: expected a new or empty"):
        art.save(tmp_path / "a")
    assert sorted(p.name for p in (tmp_path / "a").iterdir()) == ["notes.txt"]
    (tmp_path / "a" / "notes.txt").unlink()
    Artifact.load(art.save(tmp_path / "a"))  # an empty folder takes it


# -- caches ------------------------------------------------------------------------------


def test_a_damaged_simulated_set_is_said_and_simulated_again(tmp_path, monkeypatch):
    monkeypatch.setenv("COLLAR_GYM_CACHE", str(tmp_path))
    first = cached_dataset(2, seed=9, params=FAST, workers=1, progress=False)
    root = tmp_path / "simulated"
    stale = root / f".{default_key(FAST, 2, 9)}.tmp-killed"  # a killed generation's
    (stale / "data").mkdir(parents=True)
    damaged = sorted((root / default_key(FAST, 2, 9) / "data").iterdir())[1]
    damaged.write_text(damaged.read_text()[:-100] + "x,y\n")
    with pytest.warns(UserWarning, match=rf"{damaged.name}.*: simulating it again"):
        again = cached_dataset(2, seed=9, params=FAST, workers=1, progress=False)
    assert again.ids == first.ids
    np.testing.assert_array_equal(again[1].signals, first[1].signals)
    assert not stale.exists()
    # a damaged smaller set is passed over, said, when a larger one is asked for
    damaged = sorted((root / default_key(FAST, 2, 9) / "data").iterdir())[0]
    damaged.write_text("time\n")
    with pytest.warns(UserWarning, match=r"does not load .*: not reusing it"):
        grown = cached_dataset(3, seed=9, params=FAST, workers=1, progress=False)
    assert grown.ids[:2] == first.ids


def test_a_killed_store_s_temporary_entry_is_removed(tmp_path, monkeypatch):
    monkeypatch.setenv("COLLAR_GYM_CACHE", str(tmp_path / "cache"))
    episodes = [make_episode(f"e{i}", o, 40, seed=i)
                for i, o in enumerate(["mounted", "jammed", "not_mounted"])]  # fmt: skip
    folder = write_dataset(episodes, tmp_path / "ds")
    load_dataset(folder)
    (entry,) = (tmp_path / "cache" / "datasets").iterdir()
    dead, live = (entry.with_name(f"{entry.name}.tmp-{pid}") for pid in (999_999_999, os.getpid()))
    for tmp in (dead, live):
        tmp.mkdir()
        (tmp / "signals.npy").write_bytes(b"half")
    (folder / "data" / "e0.csv").touch()  # a new content: the next load stores an entry
    os.utime(folder / "data" / "e0.csv", ns=(1, 1))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        load_dataset(folder)
    left = sorted(p.name for p in (tmp_path / "cache" / "datasets").iterdir())
    assert live.name in left and dead.name not in left and len(left) == 2
