"""The MuJoCo simulator: determinism, output layout, outcomes from the physics, live API."""

from __future__ import annotations

import json
import re
import shutil

import numpy as np
import pytest

from collar_gym.data import CHANNELS, COLUMNS, PHASES, SAMPLE_PERIOD, load_dataset, write_dataset
from collar_gym.data.validate import validate_dataset
from collar_gym.simulation import (
    Conditions,
    RenderUnavailable,
    SimParams,
    Simulator,
    cached_dataset,
    class_frequencies,
    episode_conditions,
    simulate_dataset,
)
from collar_gym.simulation.dataset import default_key

#: A short protocol for tests: 1 s alignment, fast backspin and screwing (300 deg in 10 s).
FAST = SimParams(alignment_duration=1.0, backspin_speed=60.0, screw_speed=30.0)


@pytest.fixture(scope="module")
def simulator() -> Simulator:
    return Simulator(FAST)


def test_same_seed_same_episodes_whatever_the_workers():
    one = simulate_dataset(3, seed=5, workers=1, progress=False, params=FAST)
    again = simulate_dataset(3, seed=5, workers=1, progress=False, params=FAST)
    two = simulate_dataset(3, seed=5, workers=2, progress=False, params=FAST)
    for a, b, c in zip(one, again, two, strict=True):
        assert a.id == b.id == c.id
        assert a.outcome == b.outcome == c.outcome
        np.testing.assert_array_equal(a.signals, b.signals)
        np.testing.assert_array_equal(a.signals, c.signals)
        assert a.events == c.events
    other = simulate_dataset(1, seed=6, workers=1, progress=False, params=FAST)
    assert not np.array_equal(other[0].signals[:100], one[0].signals[:100])


def test_progress_in_a_log_is_a_line_per_share_of_the_episodes(capsys):
    simulate_dataset(3, seed=5, workers=1, progress=True, params=FAST)
    lines = capsys.readouterr().out.splitlines()  # captured: not a terminal
    assert [line.split(",")[0] for line in lines] == [
        f"simulating: {k}/3 episodes" for k in (1, 2, 3)
    ], lines
    assert lines[-1].endswith("about 0 s left")
    simulate_dataset(1, seed=5, workers=1, progress=False, params=FAST)
    assert capsys.readouterr().out == ""


def test_episode_conditions_do_not_depend_on_count():
    assert episode_conditions(2, 3)[1] == episode_conditions(5, 3)[1]


def test_written_dataset_validates_and_loads_back(tmp_path):
    dataset = simulate_dataset(2, seed=1, workers=1, progress=False, params=FAST)
    root = write_dataset(dataset, tmp_path / "sim")
    assert [p for p in validate_dataset(root) if p.severity == "error"] == []
    header = (root / "data" / f"{dataset[0].id}.csv").read_text().splitlines()[0]
    assert header.split(",") == list(COLUMNS)
    loaded = load_dataset(root, cache=False)
    for original, back in zip(dataset, loaded, strict=True):
        assert back.channels == CHANNELS and back.source == "sim"
        assert back.period == pytest.approx(SAMPLE_PERIOD)
        np.testing.assert_allclose(np.diff(back.time), SAMPLE_PERIOD, atol=1e-9)
        assert back.outcome == original.outcome
        np.testing.assert_allclose(back.signals, original.signals, rtol=1e-6, atol=1e-6)
        np.testing.assert_array_equal(back.phases, original.phases)
        assert back.events == pytest.approx(original.events)
        assert back.meta["conditions"] == original.meta["conditions"]


@pytest.mark.parametrize(
    ("conditions", "expected"),
    [
        (Conditions(offset=(0.0005, 0.0), thread_phase=90.0), "mounted"),
        (Conditions(offset=(0.003, 0.0), thread_phase=250.0), "mounted"),
        (Conditions(tilt=(3.0, 0.0), cross_delay=0.0), "jammed"),
        (Conditions(damage_kind="damaged", damage_severity=2.0, damage_angle=60.0), "jammed"),
        (Conditions(offset=(0.0052, 0.0)), "not_mounted"),
        (Conditions(overlap=0.7), "not_mounted"),
    ],
    ids=["aligned", "3mm-offset", "gross-tilt", "damaged-thread", "beyond-chamfer", "loose-thread"],
)
def test_hand_set_conditions_lead_to_their_outcome(simulator, conditions, expected):
    episode = simulator.run(conditions, "case")
    assert episode.outcome.value == expected, episode.meta["final"]
    final = episode.meta["final"]
    if expected == "mounted":
        assert final["advance_mm"] >= 1000 * FAST.min_advance
        assert "thread_engagement" in episode.events
    if expected == "jammed":
        assert final["rotation_lag_deg"] > FAST.stall_lag
        assert episode.events["thread_engagement"] <= episode.events["jam_onset"]


def _peak_torque(episode) -> float:
    return float(np.abs(episode.channel("mz")).max())


def test_a_good_collar_that_seats_can_stall_the_drive_and_is_mounted(simulator):
    # the face meets the structure after 150 deg of thread; tightening then stalls the drive
    episode = simulator.run(Conditions(seat_angle=150.0, clamp_rate=0.05), "seat-stall")
    final = episode.meta["final"]
    assert episode.outcome.value == "mounted", final
    assert final["seated"] == 1.0 and "seated" in episode.meta["protocol"]
    assert final["wrist_lag_deg"] > FAST.stall_lag  # the drive stalled ...
    limit = Conditions().torque_limit
    assert _peak_torque(episode) == pytest.approx(limit, rel=0.1)  # ... at its torque limit
    # the same collar on a longer pin never seats and ends at its running torque
    free = simulator.run(Conditions(seat_angle=1000.0, clamp_rate=0.05), "free")
    assert free.outcome.value == "mounted" and free.meta["final"]["seated"] == 0.0
    assert _peak_torque(free) < 0.2 * limit


def test_a_seated_collar_slipping_in_a_weak_grip_is_mounted(simulator):
    episode = simulator.run(
        Conditions(seat_angle=150.0, clamp_rate=0.05, grip_torque=0.6), "seat-slip"
    )
    final = episode.meta["final"]
    assert episode.outcome.value == "mounted", final
    assert final["grip_slip_deg"] > FAST.stall_lag and final["wrist_lag_deg"] < FAST.stall_lag
    assert _peak_torque(episode) == pytest.approx(0.6, rel=0.15)  # the slip torque


def test_a_collar_stuck_on_the_pin_while_slipping_in_the_gripper_is_jammed(simulator):
    stuck = Conditions(damage_kind="damaged", damage_severity=2.0, damage_angle=60.0)
    slipping = simulator.run(Conditions(**{**stuck.to_dict(), "grip_torque": 0.5}), "slip")
    final = slipping.meta["final"]
    assert slipping.outcome.value == "jammed", final
    # the wrist kept turning with its command: the collar stayed behind in the gripper
    assert final["wrist_lag_deg"] < FAST.stall_lag < final["grip_slip_deg"]
    assert slipping.channel("rotz")[-1] == pytest.approx(
        simulator.run(Conditions(), "free").channel("rotz")[-1], abs=5.0
    )
    # and the wrist reads the slip torque, a third of the stalled drive's
    stalled = simulator.run(stuck, "stall")
    assert stalled.outcome.value == "jammed"
    assert _peak_torque(slipping) == pytest.approx(0.5, rel=0.2)
    assert _peak_torque(slipping) < 0.5 * _peak_torque(stalled)
    assert slipping.events["thread_engagement"] < slipping.events["jam_onset"]


def test_a_stiff_collar_slipping_without_a_bind_is_not_mounted(simulator):
    episode = simulator.run(Conditions(running_torque=0.8, grip_torque=0.5), "stiff")
    assert episode.outcome.value == "not_mounted", episode.meta["final"]
    assert episode.meta["final"]["bind_nm"] == 0.0
    assert "jam_onset" not in episode.events


def test_debris_that_passes_leaves_a_jam_like_transient_on_a_good_mount(simulator):
    conditions = Conditions(
        damage_kind="debris", damage_severity=0.5, damage_angle=60.0, damage_width=40.0
    )
    episode = simulator.run(conditions, "debris")
    assert episode.outcome.value == "mounted", episode.meta["final"]
    mz = episode.channel("mz")
    assert mz.max() > 4 * conditions.running_torque  # the bind rose ...
    assert mz[-50:].mean() == pytest.approx(conditions.running_torque, abs=0.05)  # ... and passed


def test_a_debris_jam_starts_where_the_bind_it_sticks_in_rises(simulator):
    # the first hump (0.75 of the peak) passes in the grip, the second sticks: the jam's onset
    # is the second rise, and the protocol keeps the first, which released
    conditions = Conditions(
        damage_kind="debris", damage_severity=0.9, damage_angle=60.0, damage_width=40.0,
        grip_torque=1.3,
    )  # fmt: skip
    episode = simulator.run(conditions, "debris-jam")
    assert episode.outcome.value == "jammed", episode.meta["final"]
    first, onset = episode.meta["protocol"]["first_bind_rise"], episode.events["jam_onset"]
    assert episode.events["thread_engagement"] < first < onset
    assert "jam_onset" not in episode.meta["protocol"]
    mz, t = episode.channel("mz"), episode.time
    hump = mz[(t >= first) & (t < onset)]
    assert hump.min() < 0.5 * hump.max()  # the torque fell between the two rises
    # a jam with one rise has no first_bind_rise (its onset is that rise)
    single = simulator.run(
        Conditions(damage_kind="damaged", damage_severity=2.0, damage_angle=60.0)
    )
    assert single.outcome.value == "jammed" and "first_bind_rise" not in single.meta["protocol"]


def test_a_crossed_thread_advances_less_per_degree(simulator):
    crossed = simulator.run(Conditions(tilt=(2.5, 0.0), cross_delay=400.0), "crossed")
    straight = simulator.run(Conditions(), "straight")
    assert crossed.meta["cross_threaded"] and not straight.meta["cross_threaded"]
    a, b = crossed.meta["final"]["advance_mm"], straight.meta["final"]["advance_mm"]
    assert a == pytest.approx(b * (1 - FAST.cross_advance_loss * 1.0), rel=0.1)


def test_episode_layout_phases_and_events(simulator):
    episode = simulator.run(Conditions(offset=(0.003, 0.0), thread_phase=250.0), "layout")
    assert episode.signals.dtype == np.float32 and episode.signals.shape[1] == len(CHANNELS)
    assert episode.time[0] == 0.0
    np.testing.assert_allclose(np.diff(episode.time), SAMPLE_PERIOD)
    assert set(np.unique(episode.phases)) == set(range(len(PHASES)))
    assert np.all(np.diff(episode.phases) >= 0)
    # a recording starts shortly before the collar touches the pin
    assert 0.1 < episode.events["first_contact"] < 3.0
    # the axial load is near zero in the air and near the preload once pressed on the pin
    fz = episode.channel("fz")
    assert abs(fz[:5].mean()) < 1.0
    aligned = episode.phases == 0
    assert 5.0 < np.median(fz[aligned][-20:]) < 15.0
    # screwing turns the collar by the protocol's angle, carried by rotz
    rotz = episode.channel("rotz")
    start = episode.meta["protocol"]["screwing_start"]
    turned = rotz[-1] - rotz[np.searchsorted(episode.time, start)]
    assert turned == pytest.approx(FAST.screw_angle, abs=5.0)
    json.dumps(episode.meta)  # serialisable as the project's meta column


def test_live_steps_reproduce_run(simulator):
    conditions = Conditions.sample(np.random.default_rng(3), FAST)
    whole = simulator.run(conditions, "live")
    live = simulator.start(conditions, "live")
    rows = []
    assert live.phase == "alignment" and not live.done
    while not live.done:
        assert live.t == pytest.approx(len(rows) * SAMPLE_PERIOD)
        row = live.step()
        assert row.shape == (len(CHANNELS),) and row.dtype == np.float32
        rows.append(row)
    np.testing.assert_array_equal(np.stack(rows), whole.signals)
    assert live.finish().outcome == whole.outcome
    with pytest.raises(RuntimeError):
        live.step()


def test_finish_early_simulates_the_rest(simulator):
    conditions = Conditions.sample(np.random.default_rng(4), FAST)
    whole = simulator.run(conditions, "early")
    live = simulator.start(conditions, "early")
    for _ in range(100):
        live.step()
    episode = live.finish()
    assert episode.outcome == whole.outcome
    np.testing.assert_array_equal(episode.signals, whole.signals)


def test_conditions_round_trip_and_checks():
    conditions = Conditions.sample(np.random.default_rng(0))
    assert Conditions.from_dict(json.loads(json.dumps(conditions.to_dict()))) == conditions
    with pytest.raises(ValueError, match="damage_kind"):
        Conditions(damage_kind="rusty")
    with pytest.raises(ValueError, match="12 ms"):
        Simulator(SimParams(timestep=0.002, substeps=5))


def test_sampled_conditions_follow_their_distributions():
    rng = np.random.default_rng(0)
    draws = [Conditions.sample(rng) for _ in range(400)]
    offsets = np.array([np.hypot(*c.offset) for c in draws])
    assert 2.8e-3 < offsets.mean() < 3.2e-3
    kinds = [c.damage_kind for c in draws]
    assert 0.15 < (np.array(kinds) != "none").mean() < 0.35
    assert len({c.seed for c in draws}) == len(draws)


def test_cached_dataset_generates_once_then_loads(tmp_path, monkeypatch):
    monkeypatch.setenv("COLLAR_GYM_CACHE", str(tmp_path))
    first = cached_dataset(2, seed=9, params=FAST, workers=1, progress=False)
    folders = [p for p in (tmp_path / "simulated").iterdir() if p.is_dir()]
    assert len(folders) == 1 and (folders[0] / "meta.csv").exists()
    stamp = (folders[0] / "meta.csv").stat().st_mtime_ns
    second = cached_dataset(2, seed=9, params=FAST, workers=1, progress=False)
    assert (folders[0] / "meta.csv").stat().st_mtime_ns == stamp  # not regenerated
    assert second.ids == first.ids
    np.testing.assert_array_equal(second[1].signals, first[1].signals)


def test_a_cache_that_cannot_be_written_serves_its_sets_and_says_why_it_cannot_simulate(
    tmp_path, monkeypatch
):
    # a cache that cannot be written failed with a bare error naming only its lock file
    monkeypatch.setenv("COLLAR_GYM_CACHE", str(tmp_path))
    first = cached_dataset(2, seed=9, params=FAST, workers=1, progress=False)
    root = tmp_path / "simulated"
    for name in (default_key(FAST, 2, 9), default_key(FAST, 3, 9)):  # as unwritable as root's
        lock = root / (name + ".lock")
        lock.unlink(missing_ok=True)
        lock.mkdir()
    assert cached_dataset(2, seed=9, params=FAST, workers=1, progress=False).ids == first.ids
    with pytest.raises(IsADirectoryError) as caught:
        cached_dataset(3, seed=9, params=FAST, workers=1, progress=False)
    message = str(caught.value)
    assert f"{root}: cannot write the simulated sets' cache there to simulate" in message
    assert default_key(FAST, 3, 9) in message and "set $COLLAR_GYM_CACHE to another" in message
    shutil.rmtree(root)
    root.write_text("")  # not a folder
    with pytest.raises(FileExistsError, match=re.escape(f"{root}: cannot write")):
        cached_dataset(2, seed=9, params=FAST, workers=1, progress=False)


def test_a_bad_count_or_seed_leaves_nothing_in_the_cache(tmp_path, monkeypatch):
    # each left a lock file named after a set that cannot exist (n0, n2.5, s-1)
    monkeypatch.setenv("COLLAR_GYM_CACHE", str(tmp_path))
    for n, seed, message in ((0, 0, "n=0: expected"), (2.5, 0, "n=2.5: expected"),
                             (2, -1, "seed=-1: expected")):  # fmt: skip
        with pytest.raises(ValueError, match=re.escape(message)):
            cached_dataset(n, seed=seed, params=FAST, workers=1, progress=False)
    assert not (tmp_path / "simulated").exists() or not list((tmp_path / "simulated").iterdir())


def test_a_larger_cached_set_simulates_only_what_a_smaller_one_lacks(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("COLLAR_GYM_CACHE", str(tmp_path / "a"))
    cached_dataset(1, seed=8, params=FAST, workers=1, progress=False)  # another seed: not used
    cached_dataset(2, seed=9, params=FAST, workers=1, progress=True)
    assert "are cached" not in capsys.readouterr().out
    grown = cached_dataset(3, seed=9, params=FAST, workers=1, progress=True)
    out = capsys.readouterr().out
    assert f"the first 2 of 3 episodes are cached ({default_key(FAST, 2, 9)})" in out
    assert "simulating: 1/1 episodes" in out  # only the third is simulated
    monkeypatch.setenv("COLLAR_GYM_CACHE", str(tmp_path / "b"))
    direct = cached_dataset(3, seed=9, params=FAST, workers=1, progress=False)
    assert grown.ids == direct.ids
    key = default_key(FAST, 3, 9)
    a, b = tmp_path / "a" / "simulated" / key, tmp_path / "b" / "simulated" / key
    files = sorted(p.relative_to(a) for p in a.rglob("*") if p.is_file())
    assert files and files == sorted(p.relative_to(b) for p in b.rglob("*") if p.is_file())
    assert all((a / f).read_bytes() == (b / f).read_bytes() for f in files)  # the same set
    with pytest.raises(ValueError, match="expected 0 <= start < n"):
        simulate_dataset(3, seed=9, params=FAST, start=3)


def test_resolve_dataset_prefers_path_then_environment(tmp_path, monkeypatch):
    from collar_gym.sources import describe_source, resolve_dataset

    monkeypatch.delenv("COLLAR_GYM_DATA", raising=False)
    assert describe_source().startswith("the embedded default dataset")
    root = write_dataset(
        simulate_dataset(1, 2, workers=1, progress=False, params=FAST), tmp_path / "d"
    )
    monkeypatch.setenv("COLLAR_GYM_CACHE", str(tmp_path / "cache"))
    assert resolve_dataset(root).ids == ["sim2-0000"]
    monkeypatch.setenv("COLLAR_GYM_DATA", str(root))
    assert resolve_dataset().ids == ["sim2-0000"]
    assert describe_source() == f"{root} ($COLLAR_GYM_DATA)" and describe_source("x") == "x"
    monkeypatch.setenv("COLLAR_GYM_DATA", str(tmp_path / "missing"))
    with pytest.raises(FileNotFoundError, match="COLLAR_GYM_DATA"):
        resolve_dataset()


@pytest.mark.render
def test_render_gives_rgb_frames_or_skips(simulator):
    live = simulator.start(Conditions(), "render")
    for _ in range(10):
        live.step()
    try:
        frame = live.render(160, 120)
    except RenderUnavailable as error:
        pytest.skip(f"no OpenGL backend: {error}")
    assert frame.shape == (120, 160, 3) and frame.dtype == np.uint8
    assert frame.std() > 0  # not a blank image


@pytest.mark.parametrize(("size", "message"), [
    ((800, 120), "width=800: expected a whole number of pixels, 1 to 640"),
    ((160, 0), "height=0: expected a whole number of pixels, 1 to 480"),
    ((160.5, 120), "width=160.5: expected a whole number"),
])  # fmt: skip
def test_render_refuses_a_frame_size_by_name(simulator, size, message):
    # a frame wider than the offscreen buffer was reported as RenderUnavailable ("set
    # MUJOCO_GL"), which callers take for a machine without OpenGL; a height of 0 gave an
    # empty frame
    live = simulator.start(Conditions(), "render-size")
    live.step()
    with pytest.raises(ValueError, match=re.escape(message)):
        live.render(*size)


def test_simulate_command_writes_a_valid_dataset(tmp_path):
    from typer.testing import CliRunner

    from agents.cli import app

    out = tmp_path / "cli"
    result = CliRunner().invoke(
        app, ["simulate", "--episodes", "2", "--seed", "3", "--out", str(out), "--workers", "1",
              "--alignment", "1"],
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    assert len(load_dataset(out, cache=False)) == 2
    plot = CliRunner().invoke(app, ["data", "plot", str(out), "--out", str(tmp_path / "p.png")])
    assert plot.exit_code == 0, plot.output
    assert (tmp_path / "p.png").stat().st_size > 10_000


@pytest.mark.slow
def test_default_seed_class_frequencies_match_the_real_data():
    from collar_gym.simulation import default_dataset

    dataset = default_dataset(progress=False)
    shares = class_frequencies(dataset.labels)
    for name, target in {"mounted": 0.639, "not_mounted": 0.234, "jammed": 0.127}.items():
        assert abs(shares[name] - target) <= 0.03, shares
    # jam onsets spread over the screwing phase: the interquartile range spans 0.4 of it
    screwing = PHASES.index("screwing")
    fractions = []
    for e in dataset:
        if e.outcome.value == "jammed":
            start = e.time[e.phases == screwing][0]
            end = e.meta["protocol"]["screwing_end"]
            fractions.append((e.events["jam_onset"] - start) / (end - start))
    q1, q3 = np.quantile(fractions, [0.25, 0.75])
    assert q3 - q1 >= 0.4, (q1, q3)


def test_backspin_finds_the_thread_start_from_the_force_signal(simulator):
    # the start face is met after (360 - thread_phase) deg of backspin
    sharp = simulator.run(Conditions(thread_phase=270.0, start_ramp=0.0), "sharp")
    protocol = sharp.meta["protocol"]
    assert protocol["thread_start_detected"] == 1.0
    t_face = sharp.time[sharp.phases == 1][0] + 90.0 / FAST.backspin_speed
    assert t_face < protocol["backspin_end"] < t_face + 0.5
    # a worn start lets the collar slide down slowly: no click, backspin runs to its limit
    worn = simulator.run(Conditions(thread_phase=270.0, start_ramp=150.0), "worn")
    assert worn.meta["protocol"]["thread_start_detected"] == 0.0
    rotz = worn.channel("rotz")
    assert rotz.min() == pytest.approx(-FAST.backspin_max_angle, abs=2.0)


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"alignment_duration": -5}, "alignment_duration=-5: expected a number 0 or more"),
        ({"screw_speed": 0}, "screw_speed=0: expected a number above 0"),
        ({"alignment_duration": float("nan")}, "alignment_duration=nan: expected a finite"),
        ({"work_origin": (1, 2)}, "work_origin=(1, 2): expected three numbers"),
        ({"substeps": 2.5}, "substeps=2.5: expected an integer"),
        ({"p_debris": 0.7, "p_damaged": 0.5}, "p_debris + p_damaged > 1"),
        ({"clearance_min": 2e-3, "clearance_max": 1e-3}, "clearance_min > clearance_max"),
        ({"time_jitter": 0.006}, "time_jitter=0.006: expected less than half the period"),
        ({"alignment_duration": 1e12}, "expected at most 3600 s"),
        # these passed and then divided by zero in the simulator or the thread
        ({"adm_stiffness_axial": 0}, "adm_stiffness_axial=0: expected a number above 0"),
        ({"strip_overlap": 0.8}, "min_overlap >= strip_overlap: expected min_overlap below"),
        ({"backspin_window": 0}, "backspin_window=0.0: expected at least one sample period"),
        ({"damage_width_min": 0}, "damage_width_min=0: expected a number above 0"),
        # the approach runs clearance_max plus about 7.2 mm: 3952 s at 2.5 um/s, not 1000 s
        ({"approach_speed": 2.5e-6}, "the protocol may run 3952.47 s"),
        # these raised int()'s or len()'s own error, naming no field; the unit is mm
        ({"substeps": float("nan")}, "substeps=nan: expected an integer >= 1"),
        ({"substeps": None}, "substeps=None: expected an integer >= 1"),
        ({"work_origin": 5}, "work_origin=5: expected three numbers (mm)"),
    ],
)
def test_sim_params_refuse_what_the_physics_cannot_run(changes, message):
    # these ran on (a negative alignment, a negative timestep) or crashed deep in the
    # simulator (a zero speed divided by zero, NaN, an impossible allocation)
    with pytest.raises(ValueError, match=re.escape(message)):
        SimParams(**changes)
    with pytest.raises(ValueError, match=r"Conditions.torque_limit=-1: expected above 0"):
        Conditions(torque_limit=-1)
    assert SimParams(alignment_duration=20).digest() == SimParams().digest()  # 20 is 20.0


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"damage_width": 0.0}, "Conditions.damage_width=0.0: expected above 0"),
        ({"seed": 1.5}, "Conditions.seed=1.5: expected an integer, 0 or more"),
        ({"seed": -1}, "Conditions.seed=-1: expected an integer, 0 or more"),
        ({"seed": True}, "Conditions.seed=True: expected an integer, 0 or more"),
        # these raised Python's own TypeError or float() error, naming no field
        ({"offset": 0.003}, "Conditions.offset=0.003: expected 2 finite numbers (x, y)"),
        ({"tilt": ("1", "0")}, "Conditions.tilt=('1', '0'): expected 2 finite numbers (x, y)"),
        ({"ft_bias": (0.0,) * 5}, "Conditions.ft_bias=(0.0, 0.0, 0.0, 0.0, 0.0): expected 6"),
        # these ran as something else: a negative bind or clamp helped the drive, a negative
        # ramp was a sharp start, a negative seat put the structure above the collar's face
        ({"damage_severity": -1.0}, "Conditions.damage_severity=-1.0: expected 0 or more"),
        ({"clamp_rate": -0.03}, "Conditions.clamp_rate=-0.03: expected 0 or more"),
        ({"start_ramp": -5.0}, "Conditions.start_ramp=-5.0: expected 0 or more"),
        ({"seat_angle": -100.0}, "Conditions.seat_angle=-100.0: expected 0 or more"),
        ({"cross_delay": -50.0}, "Conditions.cross_delay=-50.0: expected 0 or more"),
    ],
)
def test_conditions_refuse_what_the_simulator_cannot_run(changes, message):
    # a damage width of 0 divided by zero in the thread's bind; a fractional or negative seed
    # failed only when the episode started
    with pytest.raises(ValueError, match=re.escape(message)):
        Conditions(**changes)
    assert Conditions(seed=np.int64(3)).seed == 3


def test_conditions_of_numpy_numbers_give_json_meta(simulator):
    # numpy scalars were kept as they came: the episode's meta did not serialise to JSON
    conditions = Conditions(seed=np.int64(3), friction=np.float32(0.25), clearance=np.int32(0))
    assert type(conditions.seed) is int and type(conditions.clearance) is float
    episode = simulator.run(conditions)
    assert json.loads(json.dumps(episode.meta))["conditions"]["friction"] == pytest.approx(0.25)


def test_a_hand_set_approach_the_protocol_cannot_run_is_refused(simulator):
    # a clearance of 10 km ran into a 5e6 s protocol's allocation; a taught point above the
    # start made the approach run upwards and cut the alignment to 1.4 s of its 20
    with pytest.raises(ValueError, match=r"Conditions.clearance=10000.0, fixture_z=0.0: the "
                       r"protocol would run 5\.0\d+e\+06 s .*expected at most 3600 s"):  # fmt: skip
        simulator.start(Conditions(clearance=1e4))
    with pytest.raises(ValueError, match=r"fixture_z=0.02: the taught point lies above the "
                       r"approach's start: expected fixture_z at most 0.0087"):  # fmt: skip
        simulator.start(Conditions(fixture_z=0.02))
    assert simulator.start(Conditions(fixture_z=0.008)).n_samples == 0  # below it: runs


def test_simulate_dataset_refuses_a_fractional_count_or_start():
    # n=2.0 passed the check, then range() raised a TypeError
    with pytest.raises(ValueError, match=re.escape("n=2.0: expected an integer number")):
        simulate_dataset(2.0, workers=1, progress=False)
    with pytest.raises(ValueError, match=re.escape("start=0.5: expected an integer")):
        simulate_dataset(2, workers=1, progress=False, start=0.5)
    # parameters the simulator refuses were "a simulation worker process died (killed, or out
    # of memory) ... run it again" with a traceback per worker, when run on several
    with pytest.raises(ValueError, match="must be the 12 ms RSI cycle"):
        simulate_dataset(2, workers=2, progress=False, params=SimParams(timestep=0.002, substeps=5))
    # workers=0 ran on all the cores, a negative count in this process
    for workers in (0, -1, "2"):
        with pytest.raises(ValueError, match=re.escape(f"workers={workers!r}: expected an int")):
            simulate_dataset(2, workers=workers, progress=False)


def test_time_jitter_keeps_the_samples_in_order():
    short = SimParams(alignment_duration=0.5, screw_angle=40.0, backspin_max_angle=60.0,
                      settle=0.2, time_jitter=0.005)  # fmt: skip
    episode = Simulator(short).run(Conditions(seed=3))
    steps = np.diff(episode.time)
    assert (steps > 0).all() and steps.std() > 0  # jittered, never out of order
    # the recording starts at 0 (the first stamp was jittered too, negative for some seeds)
    assert episode.time[0] == 0.0


#: The signature of four hand-set episodes per ``SIM_VERSION`` (part of the simulated data's
#: cache key), and the MuJoCo they were recorded with: outcome, samples, events (s), mean z (mm),
#: rotz (deg), fz (N) and mz (N·m), final advance (mm) and bind (N·m).
SIGNATURES = {
    ("3", "4.2.0"): [
        ("mounted", 1547, {"first_contact": 0.912, "thread_engagement": 7.692},
         (297.12686, 22.01875, 5.82233, 0.05356), 0.65153, 0.0),
        ("mounted", 1645, {"first_contact": 3.204, "thread_engagement": 8.856},
         (296.97656, -28.33778, 5.50174, 0.1609), 0.65166, 0.0),
        ("jammed", 1645, {"first_contact": 2.952, "thread_engagement": 8.856, "jam_onset": 9.048},
         (297.15814, -107.05608, 6.16723, 0.79769), 0.02809, 1.46866),
        ("not_mounted", 1512, {"first_contact": 0.78, "thread_engagement": 16.092},
         (299.43494, 40.6567, 14.06803, 0.00507), 0.07138, 0.0),
        ("jammed", 1645, {"first_contact": 3.204, "thread_engagement": 8.856, "jam_onset": 12.264},
         (297.04855, -29.48585, 5.76821, 0.56288), 0.2793, 1.1733),
    ],
}  # fmt: skip


def test_a_simulator_that_changes_its_episodes_bumps_sim_version(simulator):
    # the cache key trusts SIM_VERSION: a change to the model, the thread or the protocol that
    # alters episodes without bumping it would serve the sets cached by the old code
    import mujoco

    from collar_gym.simulation import SIM_VERSION

    recorded = dict(SIGNATURES)
    assert SIM_VERSION in {version for version, _ in recorded}, (
        f"SIM_VERSION {SIM_VERSION} has no signature here: record this test's episodes"
    )
    if (SIM_VERSION, mujoco.__version__) not in recorded:  # another engine: its own cache key
        pytest.skip(f"signatures of SIM_VERSION {SIM_VERSION} recorded with another MuJoCo")
    cases = [
        Conditions(offset=(0.003, 0.0), thread_phase=250.0, seed=1),
        Conditions(damage_kind="debris", damage_severity=0.5, damage_angle=60.0,
                   damage_width=40.0, seed=2),
        Conditions(tilt=(3.0, 0.0), cross_delay=0.0, seed=3),
        Conditions(offset=(0.0052, 0.0), seed=4),
        Conditions(damage_kind="debris", damage_severity=0.9, damage_angle=60.0,
                   damage_width=40.0, grip_torque=1.3, seed=5),
    ]  # fmt: skip
    message = "the episodes changed: bump SIM_VERSION (simulator.py) and record its signature"
    for conditions, expected in zip(cases, recorded[SIM_VERSION, mujoco.__version__], strict=True):
        episode = simulator.run(conditions)
        outcome, length, events, means, advance, bind = expected
        assert (episode.outcome.value, len(episode.time)) == (outcome, length), message
        assert episode.events == pytest.approx(events, abs=1e-6), message
        got = [
            float(episode.signals[:, CHANNELS.index(c)].mean()) for c in ("z", "rotz", "fz", "mz")
        ]
        final = episode.meta["final"]
        got += [final["advance_mm"], final["bind_nm"]]
        assert got == pytest.approx([*means, advance, bind], rel=1e-4, abs=1e-4), message
