"""A damaged artifact file is one clear error naming it, in Python and on the command line."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from classifiers.artifacts import Artifact, ArtifactError
from tests.support.artifacts import small_artifact

COMMAND = Path(sys.executable).with_name("collar-screw")


@pytest.fixture(scope="module")
def saved(tmp_path_factory) -> tuple[Path, np.ndarray, object]:
    art, data = small_artifact("cnn", epochs=1)
    path = art.save(tmp_path_factory.mktemp("art") / "a")
    return path, art.predict_proba(data), data


def copy_of(saved, tmp_path: Path) -> Path:
    import shutil

    return Path(shutil.copytree(saved[0], tmp_path / "a"))


def tensor_bytes_offset(path: Path) -> int:
    """Where the largest tensor's bytes lie in model.pt (a zip: stored, not compressed)."""
    import zipfile

    with zipfile.ZipFile(path) as z:
        info = max((i for i in z.infolist() if "/data/" in i.filename), key=lambda i: i.file_size)
        with open(path, "rb") as f:  # the local header: 30 bytes + name + extra field
            f.seek(info.header_offset + 26)
            name_len, extra_len = np.frombuffer(f.read(4), "<u2")
        return info.header_offset + 30 + int(name_len) + int(extra_len) + info.file_size // 2


def truncate(p: Path) -> None:
    p.write_bytes(p.read_bytes()[: p.stat().st_size // 2])


def empty(p: Path) -> None:
    p.write_bytes(b"")


def overwrite_middle(p: Path) -> None:
    data = bytearray(p.read_bytes())
    middle = len(data) // 2
    data[middle : middle + 64] = bytes(range(64))
    p.write_bytes(bytes(data))


def nan_in_tensor(p: Path) -> None:
    data = bytearray(p.read_bytes())
    at = tensor_bytes_offset(p)
    data[at : at + 16] = b"\xff" * 16  # four float32 NaNs
    p.write_bytes(bytes(data))


DAMAGES = {
    "truncated": truncate,
    "empty": empty,
    "overwritten": overwrite_middle,
    "nan": nan_in_tensor,
}


@pytest.mark.parametrize("damage", list(DAMAGES))
def test_a_damaged_weight_file_is_refused_by_name(saved, tmp_path, damage):
    path = copy_of(saved, tmp_path)
    DAMAGES[damage](path / "model.pt")
    with pytest.raises(ArtifactError, match=r"model\.pt: ") as caught:
        Artifact.load(path)
    assert "\n" not in str(caught.value)


def test_the_untouched_copy_loads_and_predicts_the_same(saved, tmp_path):
    path = copy_of(saved, tmp_path)
    info = json.loads((path / "artifact.json").read_text())
    assert set(info["sha256"]) == {"model.pt", "pipeline.json", "fields"}
    np.testing.assert_array_equal(Artifact.load(path).predict_proba(saved[2]), saved[1])


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda info: info.update(priors=[0.0, 0.0, 1.0]), "its fields .* differ from those saved"),
        (lambda info: info.update(period=0.010), "its fields .* differ from those saved"),
        (lambda info: info.pop("model"), r"no model: expected the fields \['model'"),
    ],
)
def test_an_edited_artifact_json_is_refused(saved, tmp_path, edit, message):
    # the files' checksums did not cover artifact.json itself: edited priors loaded silently
    path = copy_of(saved, tmp_path)
    info = json.loads((path / "artifact.json").read_text())
    edit(info)
    (path / "artifact.json").write_text(json.dumps(info))
    with pytest.raises(ArtifactError, match=rf"artifact\.json: {message}"):
        Artifact.load(path)


def saved_as_format(saved, tmp_path: Path, version: int) -> Path:
    """A copy of the artifact as format ``version`` wrote it (1: no checksums, 2: none of
    artifact.json's own fields)."""
    path = copy_of(saved, tmp_path)
    info = json.loads((path / "artifact.json").read_text())
    info["format_version"] = version
    if version == 1:
        del info["sha256"]
    else:
        del info["sha256"]["fields"]
    (path / "artifact.json").write_text(json.dumps(info))
    return path


def test_an_artifact_of_format_2_still_loads(saved, tmp_path):
    path = saved_as_format(saved, tmp_path, 2)
    np.testing.assert_array_equal(Artifact.load(path).predict_proba(saved[2]), saved[1])


def test_non_finite_weights_are_refused_even_with_a_matching_checksum(saved, tmp_path):
    path = copy_of(saved, tmp_path)
    art = Artifact.load(path)
    with torch.no_grad():
        next(art.classifier.model_.parameters()).fill_(float("nan"))
    art.save(path)  # a consistent artifact whose weights went NaN (a diverged training)
    with pytest.raises(ArtifactError, match=r"model\.pt: weights \[.*\] are not finite"):
        Artifact.load(path)


def test_a_changed_pipeline_file_is_refused(saved, tmp_path):
    path = copy_of(saved, tmp_path)
    pipeline = path / "pipeline.json"
    pipeline.write_text(pipeline.read_text().replace('"clean": false', '"clean": true'))
    with pytest.raises(ArtifactError, match=r"pipeline\.json: its SHA-256 differs"):
        Artifact.load(path)


def test_an_artifact_of_format_1_still_loads(saved, tmp_path):
    path = saved_as_format(saved, tmp_path, 1)
    np.testing.assert_array_equal(Artifact.load(path).predict_proba(saved[2]), saved[1])
    nan_in_tensor(path / "model.pt")  # no checksum: the finite check still catches NaN
    with pytest.raises(ArtifactError, match=r"model\.pt: weights .* not finite"):
        Artifact.load(path)


@pytest.mark.parametrize("damage", ["truncated", "empty"])
def test_agents_evaluate_says_one_line_naming_the_file(saved, tmp_path, damage):
    path = copy_of(saved, tmp_path)
    DAMAGES[damage](path / "model.pt")
    result = subprocess.run(
        [COMMAND, "agents", "evaluate", "--classifier", path, "--out", tmp_path / "out"],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    output = result.stdout + result.stderr
    assert result.returncode == 2, output
    assert "Traceback" not in output and "Aborted" not in output
    lines = [line for line in output.splitlines() if line.strip()]
    assert len(lines) == 1 and str(path / "model.pt") in " ".join(output.split()), output


def test_agents_evaluate_refuses_a_classifier_before_it_replaces_an_earlier_run(saved, tmp_path):
    # the artifact reads rotz, which the evaluation's environment does not observe: that was
    # found after the earlier run had been deleted; so was an --rl folder that is no agent
    from agents.common.run_folder import start_run

    earlier = start_run(tmp_path / "out", "agents evaluate", {}, progress=lambda _: None)
    (earlier / "results.json").write_text("{}")
    for extra, message in (([], "the classifier needs channels"),
                           (["--rl", str(tmp_path / "nowhere")], "no rl.json")):  # fmt: skip
        classifier = saved[0] if not extra else tmp_path / "ft"
        if extra and not classifier.exists():  # an artifact of the F/T channels alone
            art, _ = small_artifact("cnn", epochs=1, channels="ft")
            art.save(classifier)
        result = subprocess.run(
            [COMMAND, "agents", "evaluate", "--classifier", classifier, "--out", earlier, *extra],
            capture_output=True, text=True, timeout=300,
        )  # fmt: skip
        output = result.stdout + result.stderr
        assert result.returncode == 2 and message in output, output
        assert "replacing" not in output and (earlier / "results.json").is_file(), output
