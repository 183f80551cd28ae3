"""The writer of the public layout and the round trip: what is written reads back exactly."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from collar_gym.data import CHANNELS, Episode, load_dataset, write_dataset
from collar_gym.data.channels import ANGLE_CHANNELS
from tests.conftest import make_episode
from tests.support.folders import HEADER


def test_round_trip_is_lossless(tmp_path):
    episodes = [
        make_episode(f"x{i}", o, 120 + i, seed=i, source="sim")
        for i, o in enumerate(["mounted", "jammed", "not_mounted"])
    ]
    episodes[0].meta = {
        "conditions": {"lateral_error_mm": 3.1, "pitch_mm": 0.907, "seed": 4},
        "tag": 'a,b "q"',
    }
    episodes[1].events.update(jam_onset=1.23456789, thread_engagement=0.7, custom_event=0.5)
    episodes[1].period = 0.0125
    episodes[2].phases = np.r_[np.zeros(40), np.full(len(episodes[2]) - 40, 2)].astype(
        np.int8
    )  # no backspin
    extreme = np.array([3.4e38, -1.1754944e-38, 1e-45, -0.0, 123456.789, np.pi], dtype=np.float32)
    episodes[0].signals[: len(extreme), 0] = extreme
    real = make_episode("r1", "mounted", 50, seed=9)
    real.phases = None
    real.events = {}
    episodes.append(real)
    write_dataset(episodes, tmp_path / "ds")
    for cache in (False, True, True):
        loaded = load_dataset(tmp_path / "ds", cache=cache)
        assert loaded.ids == [e.id for e in episodes]
        for a, b in zip(episodes, loaded, strict=True):
            assert b.outcome is a.outcome and b.source == a.source and b.period == a.period
            assert b.signals.dtype == np.float32 and b.time.dtype == np.float64
            np.testing.assert_array_equal(b.signals, a.signals)
            np.testing.assert_array_equal(b.time, a.time)
            assert (b.phases is None) == (a.phases is None)
            if a.phases is not None:
                np.testing.assert_array_equal(b.phases, a.phases)
            assert b.events == a.events
            assert b.meta == a.meta
        (note,) = loaded.report.warnings  # episode x1's own period, beside the others'
        assert "2 sample periods (0.012 s: 3, 0.0125 s: 1)" in note


@settings(
    max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    signals=arrays(
        np.float32, (7, 18), elements=st.floats(width=32, allow_nan=False, allow_infinity=False)
    ),
    steps=arrays(np.float64, 7, elements=st.floats(1e-6, 10.0)),
)
def test_any_finite_values_round_trip_bit_for_bit(tmp_path, signals, steps):
    # the angles within +-89 degrees: no step of more than 180, which the loader unwraps
    angles = [CHANNELS.index(c) for c in ANGLE_CHANNELS]
    signals[:, angles] = np.clip(signals[:, angles], -89.0, 89.0)
    episode = Episode("h", "jammed", signals, np.cumsum(steps))
    write_dataset([episode], tmp_path / "h", overwrite=True)
    loaded = load_dataset(tmp_path / "h", cache=False)[0]
    assert loaded.signals.tobytes() == signals.tobytes()  # -0.0 and subnormals included
    assert loaded.time.tobytes() == episode.time.tobytes()


def test_round_trip_keeps_extra_columns(tmp_path):
    episode = make_episode("e1", "mounted", 30)
    episode.meta = {"extra": {"temperature": np.linspace(20, 21, 30), "tool": np.array(["A"] * 30)}}
    write_dataset([episode], tmp_path / "ds")
    assert (tmp_path / "ds/data/e1.csv").read_text().splitlines()[0] == HEADER + ",temperature,tool"
    kept = load_dataset(tmp_path / "ds", extra_columns="keep")[0]
    np.testing.assert_array_equal(
        kept.meta["extra"]["temperature"], episode.meta["extra"]["temperature"]
    )
    assert kept.meta["extra"]["tool"].tolist() == ["A"] * 30
    assert "extra" not in load_dataset(tmp_path / "ds")[0].meta


def test_loaded_arrays_are_read_only(tmp_path):
    write_dataset([make_episode("a", "mounted", 20)], tmp_path / "ds")
    for cache in (False, True):
        episode = load_dataset(tmp_path / "ds", cache=cache)[0]
        with pytest.raises(ValueError, match="read-only"):
            episode.signals[0, 0] = 1.0


def test_writer_refuses_what_it_cannot_write_back(tmp_path):
    bad_id = make_episode("a/b", "mounted", 12)
    with pytest.raises(ValueError, match="not a plain file stem"):
        write_dataset([bad_id], tmp_path / "ds")
    subset = make_episode("a", "mounted", 12).select("ft")
    with pytest.raises(ValueError, match="needs all of"):
        write_dataset([subset], tmp_path / "ds")
    nan = make_episode("a", "mounted", 12)
    nan.signals[3, 3] = np.nan
    with pytest.raises(ValueError, match="finite"):
        write_dataset([nan], tmp_path / "ds")
    backwards = make_episode("a", "mounted", 12)
    backwards.phases = np.array([0, 1, 2, 1, 2, 2, 2, 2, 2, 2, 2, 2], dtype=np.int8)
    with pytest.raises(ValueError, match="phases must run"):
        write_dataset([backwards], tmp_path / "ds")
    assert not (tmp_path / "ds").exists()  # nothing half-written


@pytest.mark.parametrize(
    ("meta", "events", "message"),
    [
        ({"extra": {"Torque2": np.zeros(12)}}, {}, "extra column 'Torque2' must be a lower-case"),
        ({"extra": {"p,q": np.zeros(12)}}, {}, "extra column 'p,q' must be"),
        ({"extra": {"": np.zeros(12)}}, {}, "extra column '' must be"),
        ({"extra": {"fz": np.zeros(12)}}, {}, "not one of the 19 columns"),
        ({"extra": {"t": np.zeros(5)}}, {}, r"has shape \(5,\): expected 12 values"),
        ({"extra": {"note": np.array(["a,b"] * 12)}}, {}, "text with commas"),
        ({"extra": 5}, {}, "meta\\['extra'\\] is int: expected a dict"),
        ({}, {"Slip": 0.01}, "event 'Slip' must be a lower-case name"),
    ],
)
def test_writer_refuses_names_the_loader_would_change(tmp_path, meta, events, message):
    write_dataset([make_episode("a", "mounted", 12)], tmp_path / "ds")
    bad = make_episode("b", "jammed", 12)
    bad.meta, bad.events = meta, events
    with pytest.raises(ValueError, match=message):
        write_dataset([bad], tmp_path / "ds", overwrite=True)
    # refused before anything is written: the dataset there is intact
    assert [e.id for e in load_dataset(tmp_path / "ds", cache=False)] == ["a"]


def test_writer_overwrite(tmp_path):
    write_dataset(
        [make_episode("a", "mounted", 12), make_episode("b", "jammed", 12)], tmp_path / "ds"
    )
    with pytest.raises(FileExistsError, match="overwrite=True"):
        write_dataset([make_episode("c", "mounted", 12)], tmp_path / "ds")
    write_dataset([make_episode("c", "mounted", 12)], tmp_path / "ds", overwrite=True)
    assert sorted(p.name for p in (tmp_path / "ds/data").iterdir()) == ["c.csv"]
    (tmp_path / "other").mkdir()
    (tmp_path / "other/notes.txt").write_text("mine")
    with pytest.raises(FileExistsError, match="not a dataset folder"):
        write_dataset([make_episode("c", "mounted", 12)], tmp_path / "other", overwrite=True)


@pytest.mark.parametrize(
    "ids", [("x1", "X1"), ("caf\u00e9", "cafe\u0301"), ("stra\u00dfe", "STRASSE")]
)
def test_writer_refuses_ids_that_name_one_file_to_the_loader(tmp_path, ids):
    # the loader matches a file ignoring case and Unicode form (a macOS zip stores names
    # decomposed): such ids would be one file there, and one episode lost
    episodes = [make_episode(i, "mounted", 12) for i in ids]
    with pytest.raises(ValueError, match="repeat \\(ignoring case and Unicode form\\)") as e:
        write_dataset(episodes, tmp_path / "ds")
    assert all(repr(i) in str(e.value) for i in ids)
    assert not (tmp_path / "ds").exists()
