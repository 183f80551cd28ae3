"""The study's pre-processing fits the data: other recordings run, bad choices stop before any trial."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from classifiers.preprocess import ConfigError, resolve_preprocessing
from classifiers.study import StudyConfig, run_study
from collar_gym.data import CHANNELS, Dataset, Episode, write_dataset
from tests.support.contact import contact_episode
from tests.support.learnable import learnable_dataset

torch.set_num_threads(1)
COMMAND = Path(sys.executable).with_name("collar-screw")
#: Another robot's recordings: wrist F/T at 21 ms, 15 samples, already in contact.
SHORT_PERIOD, SHORT_LENGTH = 0.021, 15


def short_episode(episode_id: str, outcome: str, seed: int) -> Episode:
    """15 samples that start in contact (the force is far from zero from the first sample)."""
    rng = np.random.default_rng(seed)
    s = rng.normal(scale=0.3, size=(SHORT_LENGTH, len(CHANNELS)))
    t = np.arange(SHORT_LENGTH) / SHORT_LENGTH
    fz, mz = CHANNELS.index("fz"), CHANNELS.index("mz")
    s[:, fz] += (
        -25.0 + {"mounted": -5.0 * t, "not_mounted": 2.0 * t, "jammed": -15.0 * t**2}[outcome]
    )
    s[:, mz] += {"mounted": 1.0 * t, "not_mounted": 0.1 * t, "jammed": 3.0 * np.sqrt(t)}[outcome]
    s[:, mz] *= rng.uniform(0.8, 1.2)
    time = 3.0 + np.arange(SHORT_LENGTH) * SHORT_PERIOD
    return Episode(episode_id, outcome, s.astype(np.float32), time, period=SHORT_PERIOD)


def short_dataset(counts=(36, 14, 10), seed=0) -> Dataset:
    outcomes = ["mounted"] * counts[0] + ["not_mounted"] * counts[1] + ["jammed"] * counts[2]
    order = np.random.default_rng(seed).permutation(len(outcomes))
    return Dataset([short_episode(f"r{i:03d}", outcomes[j], i) for i, j in enumerate(order)])


@pytest.fixture(scope="module")
def short_folder(tmp_path_factory) -> Path:
    return write_dataset(short_dataset(), tmp_path_factory.mktemp("short") / "data")


def study_args(data: Path, out: Path, *extra: str) -> list[str]:
    return [
        "study", "--profile", "quick", "--models", "lstm", "--treatments", "balanced",
        "--trials", "1", "--folds", "2", "--epochs", "20", "--data", str(data), "--out", str(out),
        *extra,
    ]  # fmt: skip


def test_the_study_runs_on_short_recordings_that_start_in_contact(
    short_folder, tmp_path, record_property
):
    from agents.cli import app

    out = tmp_path / "out"
    result = CliRunner().invoke(app, study_args(short_folder, out, "--no-sync"))
    assert result.exit_code == 0, result.output
    said = " ".join(result.output.split())
    # the default length and the quick profile's 50 segments do not fit 15 samples: adapted, said
    assert "pre-processing: sync off, length 15, PAA to 15 segments, outlier cleaning on" in said
    assert "length 15 chosen automatically" in said and "PAA to 15 segments chosen" in said
    report = (out / "report.md").read_text()
    assert "pre-processing used: sync off, length 15, PAA to 15 segments" in report
    run = json.loads((out / "results.json").read_text())["runs"][0]
    balanced = run["test"]["balanced_accuracy"]
    record_property("short recordings: test balanced accuracy (lstm/balanced/ft)", balanced)
    assert balanced >= 0.5  # above chance (1/3): the models learn from such recordings
    artifact = json.loads((out / "models" / "lstm-balanced-ft" / "artifact.json").read_text())
    assert artifact["length"] == 15 and artifact["period"] == pytest.approx(SHORT_PERIOD)


def test_the_default_sync_stops_before_any_trial_naming_the_option(short_folder, tmp_path):
    out = tmp_path / "out"
    result = subprocess.run(
        [COMMAND, *study_args(short_folder, out)], capture_output=True, text=True, timeout=300
    )
    assert result.returncode == 2, result.stdout + result.stderr
    assert "Traceback" not in result.stdout + result.stderr
    errors = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(errors) == 1 and "pass --no-sync" in errors[0], result.stderr
    assert "48 of 48 training episodes have no detectable first contact" in errors[0]
    assert "trial 0" not in result.stdout and not (out / "optuna.db").exists()


def test_paper_values_are_kept_on_collar_like_recordings():
    train = Dataset([contact_episode(f"c{i}", contact=60, length=4000, seed=i) for i in range(6)])
    chosen = resolve_preprocessing(train, inputs=("ft",), requested={"clean": False})
    assert chosen.params == {"sync": True, "length": 5000, "segments": 200, "clean": False}
    assert chosen.notes == ()


def test_explicit_values_are_kept_and_auto_is_the_shortest():
    train = short_dataset((6, 3, 3))
    chosen = resolve_preprocessing(train, {"sync": False, "length": "auto", "segments": 40})
    assert chosen.params["length"] == 15 and chosen.params["segments"] == 40
    assert "length auto: 15, the shortest training episode" in chosen.describe()
    assert "40 PAA segments of 15 samples repeat samples (as asked)" in chosen.describe()
    chosen = resolve_preprocessing(train, {"sync": False, "length": 12})
    assert chosen.params["length"] == 12 and chosen.params["segments"] == 12


@pytest.mark.parametrize(
    "requested, match",
    [
        ({"sync": True}, r"--sync was asked, but 12 of 12 .* pass --no-sync"),
        ({"sync": False, "length": 0}, r"--length 0: expected a positive number"),
        ({"sync": False, "length": "longest"}, r"--length 'longest'"),
        ({"sync": False, "segments": 0}, r"--segments 0"),
        ({"sync": False, "pad": "mirror"}, r"unknown pad mode 'mirror'"),
    ],
)
def test_what_the_data_cannot_take_is_one_line_naming_the_option(requested, match):
    with pytest.raises(ConfigError, match=match) as caught:
        resolve_preprocessing(short_dataset((6, 3, 3)), requested)
    assert "\n" not in str(caught.value)


def test_run_study_checks_folds_and_pre_processing_before_any_trial(tmp_path):
    data = learnable_dataset((24, 10, 6))
    config = StudyConfig(models=("mlp",), treatments=("original",), inputs=("ft",), trials=1,
                         folds=6, epochs=1)  # fmt: skip
    with pytest.raises(ConfigError, match=r"--folds 6: the training part has only 'jammed' 5"):
        run_study(data, config, tmp_path / "a", progress=None)
    with pytest.raises(ConfigError, match=r"pass --no-sync"):
        run_study(short_dataset(), config, tmp_path / "b", progress=None)
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


def test_a_bad_length_is_a_usage_error(short_folder, tmp_path):
    from agents.cli import app

    result = CliRunner().invoke(app, study_args(short_folder, tmp_path / "o", "--length", "ten"))
    assert (
        result.exit_code == 2 and "expected a positive number of samples or 'auto'" in result.output
    )


def test_the_automatic_length_is_not_set_by_a_recording_cleaning_removes():
    from tests.support.contact import contact_dataset

    episodes = list(contact_dataset())
    episodes[0] = contact_episode(
        "cut", "mounted", contact=40, length=60, seed=0
    )  # 20 after contact
    resolved = resolve_preprocessing(Dataset(episodes), inputs=("ft",))
    assert resolved.params["length"] > 20 and "that outlier cleaning keeps" in resolved.describe()
    unclean = resolve_preprocessing(Dataset(episodes), inputs=("ft",), requested={"clean": False})
    assert unclean.params["length"] == 20  # without cleaning the cut recording is kept: its length
