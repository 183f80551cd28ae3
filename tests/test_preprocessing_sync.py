"""Synchronisation at first contact, on synthetic episodes whose contact we place."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from collar_gym.data import SAMPLE_PERIOD
from collar_gym.preprocessing import (
    CONTACT_THRESHOLD_N,
    contact_deviation,
    first_contact_index,
    synchronise,
)
from collar_gym.preprocessing.sync import first_run
from tests.support.contact import FORCE, contact_episode


@settings(max_examples=25, deadline=None)
@given(contact=st.integers(30, 300), seed=st.integers(0, 10_000), noise=st.floats(0.0, 0.3))
def test_finds_the_contact_we_placed(contact, seed, noise):
    ep = contact_episode(contact=contact, seed=seed, noise=noise)
    assert first_contact_index(ep) == contact
    assert ep.events["first_contact"] == pytest.approx(contact * SAMPLE_PERIOD)


def test_agrees_with_a_recorded_first_contact_event():
    ep = contact_episode(contact=123)
    i = first_contact_index(ep)
    assert abs(ep.time[i] - ep.events["first_contact"]) <= SAMPLE_PERIOD


def test_never_in_contact_returns_none_and_synchronise_says_why():
    ep = contact_episode("free", contact=None)
    assert first_contact_index(ep) is None
    with pytest.raises(ValueError, match=r"episode free: no first contact found.*never exceeded"):
        synchronise(ep)


def test_noise_spike_shorter_than_min_samples_is_not_contact():
    ep = contact_episode(contact=200)
    ep.signals[100:102, FORCE[2]] -= 50.0  # two samples: a spike, not a contact
    assert first_contact_index(ep) == 200
    assert first_contact_index(ep, min_samples=1) == 100


def test_threshold_is_the_floor_or_the_noise_level():
    quiet = contact_episode(noise=0.0)
    assert contact_deviation(quiet)[1] == CONTACT_THRESHOLD_N  # noiseless: the floor
    noisy = contact_episode(noise=2.0, push=80.0)
    d, thr = contact_deviation(noisy)
    assert thr > 5.0  # adapts to a noisy sensor
    assert first_contact_index(noisy) == 60
    # a gentle touch below the floor is not contact; lowering the floor finds it
    soft = contact_episode(noise=0.0, push=1.5)
    assert first_contact_index(soft) is None
    assert first_contact_index(soft, threshold=0.5) == 60


def test_is_causal_on_prefixes():
    ep = contact_episode(contact=90, noise=0.2, seed=3)
    forces = ep.signals[:, FORCE]
    assert first_contact_index(forces[:92]) is None  # 2 samples past contact: not yet
    early = contact_episode(contact=15, noise=0.2, seed=3).signals[:, FORCE]
    assert first_contact_index(early[:24]) is None  # baseline (25 samples) not complete yet
    assert first_contact_index(early[:25]) == first_contact_index(early) == 15
    for t in (93, 150, 400):
        assert first_contact_index(forces[:t]) == 90


def test_synchronise_cuts_and_shifts_consistently():
    ep = contact_episode(contact=80, length=300)
    ep.events["thread_engagement"] = 2.0
    s = synchronise(ep)
    assert len(s) == 220 and s.time[0] == 0.0
    np.testing.assert_allclose(s.time, ep.time[80:] - ep.time[80])
    np.testing.assert_array_equal(s.signals, ep.signals[80:])
    np.testing.assert_array_equal(s.phases, ep.phases[80:])
    offset = ep.time[80]
    assert s.meta["sync"] == {"index": 80, "offset_s": offset}
    assert s.events["thread_engagement"] == pytest.approx(2.0 - offset)
    assert s.events["first_contact"] == pytest.approx(0.0)  # recorded contact == detected
    # original times are recoverable, and the input is untouched
    assert s.events["thread_engagement"] + s.meta["sync"]["offset_s"] == pytest.approx(2.0)
    assert len(ep) == 300 and "sync" not in ep.meta


def test_needs_the_force_channels():
    ep = contact_episode().select(["mx", "my", "mz"])
    with pytest.raises(ValueError, match="needs channels"):
        first_contact_index(ep)
    with pytest.raises(ValueError, match=r"shape \(T, 3\)"):
        first_contact_index(np.zeros((10, 2)))


def test_first_run_is_none_without_room_for_a_run():
    assert first_run(np.ones(2, dtype=bool), 3) is None
    assert first_run(np.zeros(0, dtype=bool), 1) is None
    assert first_run(np.ones(3, dtype=bool), 3) == 0


def test_synchronise_says_when_an_episode_is_too_short_for_the_detector():
    ep = contact_episode("short", contact=5, length=20)  # it does touch, at sample 5
    with pytest.raises(ValueError, match=r"short: .*20 samples, fewer than the 25 the detector"):
        synchronise(ep)
    assert len(synchronise(ep, baseline_samples=4)) == 15
