"""What the real dataset's files do that the simulator's do not: wrapped angles, other id
and label columns, ids that differ in case or Unicode form, spaced trailing commas, time in
another unit, hand-written phase starts and events off the recording; and an in-place edit
that a stat-keyed cache entry cannot see."""

from __future__ import annotations

import os
import unicodedata

import numpy as np
import pytest
from typer.testing import CliRunner

from agents.cli import app
from collar_gym.data import CHANNELS, COLUMNS, DataError, load_dataset, validate_dataset
from tests.support.folders import HEADER, make_folder, rows_text


@pytest.fixture(autouse=True)
def _private_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("COLLAR_GYM_CACHE", str(tmp_path / "cache"))


def turning_file(start: float = 170.0, rate: float = 5.0, n: int = 40) -> str:
    """Rows whose ``rotz`` turns by ``rate`` degrees a sample from ``start``, reported in
    (-180, 180] as the controller does, and whose ``rotx`` sits at about 180 (the tool
    pointing down), flickering between +180 and -180."""
    turn = start + rate * np.arange(n)
    wrapped = (turn + 180.0) % 360.0 - 180.0
    flicker = np.where(np.arange(n) % 3 == 0, -179.9, 179.95)
    lines = []
    for i in range(n):
        cells = [f"{i * 0.012!r}"] + [f"{0.1 * i:g}"] * 18
        cells[COLUMNS.index("rotz")] = f"{wrapped[i]:.4f}"
        cells[COLUMNS.index("rotx")] = f"{flicker[i]:.4f}"
        lines.append(",".join(cells))
    return HEADER + "\n" + "\n".join(lines) + "\n"


def test_wrapped_angles_are_unwrapped_and_continuous_ones_kept_bit_for_bit(tmp_path):
    from collar_gym.data.episode_file import unwrap_angles

    make_folder(tmp_path / "ds", "id,outcome\na,mounted\n", {"a.csv": turning_file()})
    episode = load_dataset(tmp_path / "ds")[0]
    rotz = episode.channel("rotz").astype(np.float64)
    assert np.allclose(np.diff(rotz), 5.0, atol=1e-3)  # 170, 175, ... 365: no jump of 360
    assert rotz[-1] == pytest.approx(170.0 + 5.0 * 39, abs=1e-3)
    rotx = episode.channel("rotx")
    assert np.abs(np.diff(rotx)).max() < 0.2  # about 180 throughout, not +-180
    continuous = np.cumsum(np.random.default_rng(0).normal(size=(500, 3)), axis=0).astype(
        np.float32
    ) * np.float32(30)  # steps well under 180: nothing to unwrap
    assert unwrap_angles(continuous).tobytes() == continuous.tobytes()


def test_ids_that_name_one_file_twice_are_refused(tmp_path):
    meta = "id,outcome\nx1,mounted\nX1,jammed\n"
    make_folder(tmp_path / "ds", meta, {"x1.csv": HEADER + "\n" + rows_text()})
    with pytest.raises(
        DataError, match=r"'X1' \(line 3 of meta.csv\).* line 2 \('x1'\) already takes"
    ):
        load_dataset(tmp_path / "ds")
    problems = validate_dataset(tmp_path / "ds")
    assert [p.row for p in problems if "already takes" in p.reason] == [None]


def test_an_id_in_another_unicode_form_matches_its_file(tmp_path):
    composed = unicodedata.normalize("NFC", "essai-é")
    decomposed = unicodedata.normalize("NFD", composed)
    assert composed != decomposed
    meta = f"id,outcome\n{composed},mounted\n"
    make_folder(tmp_path / "ds", meta, {f"{decomposed}.csv": HEADER + "\n" + rows_text()})
    (episode,) = load_dataset(tmp_path / "ds")
    assert episode.id == composed


def test_the_id_column_is_the_one_that_names_the_files(tmp_path):
    meta = "id,file,label\n0,x7.csv,Mounted\n1,x8.csv,Jammed\n"
    files = {f"{n}.csv": HEADER + "\n" + rows_text() for n in ("x7", "x8")}
    make_folder(tmp_path / "ds", meta, files)
    dataset = load_dataset(tmp_path / "ds")
    assert dataset.ids == ["x7", "x8"] and [e.meta["id"] for e in dataset] == ["0", "1"]


def test_the_id_column_counts_files_as_the_matching_finds_them(tmp_path):
    # a Windows export's X7.CSV is the file of id x7: the choice of the id column once saw
    # only *.csv names and took the running number, whose files do not exist
    meta = "id,file,label\n0,x7,Mounted\n1,x8,Jammed\n"
    files = {f"{n}.CSV": HEADER + "\n" + rows_text() for n in ("X7", "X8")}
    make_folder(tmp_path / "ds", meta, files)
    assert load_dataset(tmp_path / "ds").ids == ["x7", "x8"]


def test_spaced_trailing_commas_and_blank_lines_are_read_and_counts_named(tmp_path):
    spaced = ", ".join(COLUMNS) + ", \n"
    for line in rows_text(6).splitlines():
        spaced += line.replace(",", ", ") + ", \n" + (" \n" if line.startswith("0.024") else "")
    too_many = HEADER + ",\n" + rows_text(3).replace("\n", ",9,\n", 1)
    make_folder(
        tmp_path / "ds",
        "id,outcome\ns,mounted\nt,mounted\n",
        {"s.csv": spaced, "t.csv": too_many},
    )
    with pytest.warns(UserWarning, match="skipped 1 bad episode"):
        (episode,) = load_dataset(tmp_path / "ds", on_error="skip")
    assert episode.id == "s" and len(episode) == 6
    (problem,) = [p for p in validate_dataset(tmp_path / "ds") if p.severity == "error"]
    assert (
        problem.file == "data/t.csv"
        and "the row has 20 fields: the header has 19" in problem.reason
    )


def test_time_in_milliseconds_and_mixed_periods_are_warned(tmp_path):
    ms = HEADER + "\n" + "".join(",".join([str(12 * i)] + ["0"] * 18) + "\n" for i in range(20))
    files = {"s.csv": HEADER + "\n" + rows_text(20), "ms.csv": ms}
    make_folder(tmp_path / "ds", "id,outcome\ns,mounted\nms,jammed\n", files)
    dataset = load_dataset(tmp_path / "ds")
    warnings = dataset.report.warnings
    assert any("ms.csv" in w and "12 s" in w and "milliseconds" in w for w in warnings)
    assert any("2 sample periods (0.012 s: 1, 12 s: 1)" in w for w in warnings)
    reasons = [p.reason for p in validate_dataset(tmp_path / "ds") if p.severity == "warning"]
    assert any("milliseconds" in r for r in reasons) and any("sample periods" in r for r in reasons)


def test_validate_cache_finds_an_edit_the_stat_key_cannot_see(tmp_path):
    root = make_folder(
        tmp_path / "ds", "id,outcome\na,mounted\n", {"a.csv": HEADER + "\n" + rows_text()}
    )
    load_dataset(root, cache_key="stat")  # the entry
    file = root / "data" / "a.csv"
    before = os.stat(file)
    text = file.read_text()
    file.write_text(text.replace(",1.1,", ",7.7,", 1))  # same size
    os.utime(file, ns=(before.st_atime_ns, before.st_mtime_ns))
    x = CHANNELS.index("x")
    assert load_dataset(root, cache_key="stat")[0].signals[1, x] == np.float32(1.1)  # still served
    result = CliRunner().invoke(app, ["data", "validate", str(root), "--cache"])
    assert result.exit_code == 1
    assert "stale, episode 'a': its signals differ from the CSV files'" in result.output
    file.write_text(text)
    os.utime(file, ns=(before.st_atime_ns, before.st_mtime_ns))
    result = CliRunner().invoke(app, ["data", "validate", str(root), "--cache"])
    assert result.exit_code == 0 and "stale" not in result.output, result.output


def test_a_file_without_velocity_columns_gets_the_pose_derivative(tmp_path):
    full = turning_file().splitlines()
    keep = len(COLUMNS) - 6  # time, the pose and F/T: the header ends at mz, with its comma
    cut = [",".join(line.split(",")[:keep]) + "," for line in full]
    make_folder(tmp_path / "ds", "id,outcome\na,mounted\n", {"a.csv": "\n".join(cut) + "\n"})
    dataset = load_dataset(tmp_path / "ds")
    (note,) = dataset.report.warnings
    assert "1 data file(s) have no velocity columns" in note
    episode = dataset[0]
    assert np.allclose(episode.channel("vrotz"), 5.0 / 0.012, rtol=1e-3)  # the unwrapped turn
    assert np.allclose(episode.channel("vx"), 0.1 / 0.012, rtol=1e-3)
    (problem,) = validate_dataset(tmp_path / "ds")
    assert problem.severity == "warning" and "no velocity columns" in problem.reason
    partial = [",".join(line.split(",")[:-1]) for line in full]  # vrotz alone missing
    make_folder(tmp_path / "ds2", "id,outcome\na,mounted\n", {"a.csv": "\n".join(partial) + "\n"})
    with pytest.raises(DataError, match="missing required column vrotz"):
        load_dataset(tmp_path / "ds2")


def test_ignored_columns_are_named_once_for_the_dataset(tmp_path):
    lines = (HEADER + "\n" + rows_text()).splitlines()
    text = "\n".join([lines[0] + ",temperature"] + [line + ",21.5" for line in lines[1:]]) + "\n"
    make_folder(
        tmp_path / "ds", "id,outcome\na,mounted\nb,jammed\n", {"a.csv": text, "b.csv": text}
    )
    (note,) = load_dataset(tmp_path / "ds").report.warnings
    assert "ignored: temperature (2 file(s))" in note and "extra_columns='keep'" in note
    kept = load_dataset(tmp_path / "ds", extra_columns="keep")
    assert kept.report.warnings == [] and kept[0].meta["extra"]["temperature"][0] == 21.5
    (problem,) = validate_dataset(tmp_path / "ds")
    assert problem.severity == "warning" and "temperature" in problem.reason


def test_phase_starts_that_leave_samples_without_a_phase_are_refused(tmp_path):
    # rows at 0.0 ... 0.048 s; "a" annotates only the screwing start, "b" a backspin start in
    # milliseconds: the loader once labelled the samples before them "alignment", a phase
    # meta.csv leaves empty, and loaded "b" as all alignment
    meta = (
        "id,outcome,alignment_start,backspin_start,screwing_start\n"
        "a,mounted,,,0.024\nb,jammed,0.0,24,\nc,mounted,0.0,0.024,0.036\n"
    )
    files = {f"{i}.csv": HEADER + "\n" + rows_text() for i in "abc"}
    root = make_folder(tmp_path / "ds", meta, files)
    with pytest.raises(DataError, match=r"screwing starts at 0.024 s, after the first sample") as e:
        load_dataset(root)
    assert (e.value.path.name, e.value.row, e.value.column) == ("meta.csv", 2, "screwing_start")
    with pytest.warns(UserWarning, match="skipped 2 bad episode"):
        ds = load_dataset(root, on_error="skip")
    assert ds.ids == ["c"] and ds[0].phases.tolist() == [0, 0, 1, 2, 2]
    assert [i for i, _ in ds.report.skipped] == ["a", "b"]
    assert "after the last sample of data/b.csv (0.048 s)" in ds.report.skipped[1][1]
    found = {(p.file, p.row, p.column) for p in validate_dataset(root) if p.severity == "error"}
    assert found == {("meta.csv", 2, "screwing_start"), ("meta.csv", 3, "backspin_start")}


def test_event_times_outside_the_recording_are_warned_about_with_line_and_column(tmp_path):
    # rows at 0.0 ... 0.048 s: a first contact written in milliseconds, an own event before
    # the first sample; loaded as written, but said (they were loaded without a word)
    meta = "id,outcome,first_contact,event_pause\na,mounted,24,\nb,jammed,0.024,-1.0\n"
    files = {f"{i}.csv": HEADER + "\n" + rows_text() for i in "ab"}
    root = make_folder(tmp_path / "ds", meta, files)
    ds = load_dataset(root)
    assert ds.by_id("a").events == {"first_contact": 24.0}
    assert ds.by_id("b").events == {"first_contact": 0.024, "pause": -1.0}
    first, second = ds.report.warnings
    assert "meta.csv, line 2, column 'first_contact': event first_contact at 24.0 s" in first
    assert "outside the recording of data/a.csv (0.0 to 0.048 s)" in first
    assert "meta.csv, line 3, column 'event_pause'" in second
    found = [(p.file, p.row, p.column, p.severity) for p in validate_dataset(root)]
    assert found == [
        ("meta.csv", 2, "first_contact", "warning"),
        ("meta.csv", 3, "event_pause", "warning"),
    ]


def test_the_label_column_is_the_one_that_spells_outcomes(tmp_path):
    # a numeric code under "label" beside the names under "class": the codes are not guessed
    # (the loader once took "label" by its name and refused every row), the names are read
    meta = "id,label,class\nx7,0,Mounted\nx8,2,Jammed\n"
    files = {f"{n}.csv": HEADER + "\n" + rows_text() for n in ("x7", "x8")}
    make_folder(tmp_path / "ds", meta, files)
    dataset = load_dataset(tmp_path / "ds")
    assert [e.outcome.value for e in dataset] == ["mounted", "jammed"]
    assert [e.meta["label"] for e in dataset] == ["0", "2"]  # kept, as any other column
