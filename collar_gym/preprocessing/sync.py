"""Synchronisation of episodes at the first contact between collar and pin.

A recording begins with the collar in free air: the F/T sensor then reads a constant
bias (the gripper and collar weight, sensor offset) plus noise. Contact shows as the
force vector leaving that baseline. The detector is causal: on a prefix of at least
``baseline_samples`` samples that holds ``min_samples`` samples past the contact, it finds
the contact of the whole episode, so the same code serves offline data and online prefixes.

The threshold on the deviation ``d = |f - median(f[:baseline_samples])|`` is

    ``max(threshold, median(d_base) + k * 1.4826 * MAD(d_base))``

- the second term adapts to the sensor's own noise (1.4826 * MAD estimates the standard
  deviation of Gaussian noise; ``k = 6`` keeps false triggers on noise negligible);
- the absolute floor ``threshold`` (default 2 N) keeps an almost noiseless baseline
  (simulated or quantised data) from triggering on tiny fluctuations. Under the
  admittance controller's axial stiffness of 4400 N/m, 2 N is a compression of about
  0.45 mm, far below the forces of a collar pressed onto a pin, so no real contact is missed
  for long.

``min_samples`` consecutive samples (default 3, 36 ms) must exceed it, so that a single
noise spike is not taken for contact.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from collar_gym.data import Episode

#: The force channels whose vector magnitude detects contact.
FORCE_CHANNELS: tuple[str, str, str] = ("fx", "fy", "fz")
#: Absolute floor of the contact threshold, in N (see the module docstring).
CONTACT_THRESHOLD_N = 2.0
#: Multiplier of the baseline's robust spread.
CONTACT_K = 6.0
#: Free-air samples at the start of a recording that define the baseline (0.3 s at 12 ms).
BASELINE_SAMPLES = 25
#: Consecutive samples above the threshold that make a contact.
MIN_CONTACT_SAMPLES = 3


def _forces(source: Episode | np.ndarray) -> np.ndarray:
    """The (T, 3) force samples of an episode, or the array itself."""
    if isinstance(source, Episode):
        missing = [c for c in FORCE_CHANNELS if c not in source.channels]
        if missing:
            raise ValueError(
                f"episode {source.id}: contact detection needs channels {list(FORCE_CHANNELS)}; "
                f"missing {missing}"
            )
        idx = [source.channels.index(c) for c in FORCE_CHANNELS]
        return np.asarray(source.signals[:, idx], dtype=np.float64)
    forces = np.asarray(source, dtype=np.float64)
    if forces.ndim != 2 or forces.shape[1] != 3:
        raise ValueError(f"expected forces of shape (T, 3) (fx, fy, fz), got {forces.shape}")
    return forces


def contact_deviation(
    source: Episode | np.ndarray,
    threshold: float = CONTACT_THRESHOLD_N,
    k: float = CONTACT_K,
    baseline_samples: int = BASELINE_SAMPLES,
) -> tuple[np.ndarray, float]:
    """The force deviation from the free-air baseline and the contact threshold.

    :param source: an episode with ``fx, fy, fz``, or a (T, 3) array of those forces in N.
    :param threshold: the absolute floor of the threshold, in N.
    :param k: multiplier of the baseline's robust spread (1.4826 * MAD).
    :param baseline_samples: the first samples that define the free-air baseline.
    :return: ``(d, thr)``: deviation ``|f - f_baseline|`` of shape (T,) in N, and the threshold.
    """
    if baseline_samples < 1:
        raise ValueError(f"baseline_samples must be at least 1, got {baseline_samples}")
    forces = _forces(source)
    if len(forces) == 0:
        return np.zeros(0), float(threshold)
    centre, thr = contact_baseline(forces[:baseline_samples], threshold, k)
    return deviation(forces, centre), thr


def deviation(forces: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """``|f - centre|`` of (T, 3) forces, row by row (so any slice of rows gives the same values)."""
    return np.linalg.norm(forces - centre, axis=1)


def contact_baseline(base: np.ndarray, threshold: float, k: float) -> tuple[np.ndarray, float]:
    """The free-air centre and the contact threshold of :func:`contact_deviation`.

    :param base: the (b, 3) free-air force samples, float64.
    :param threshold: the absolute floor of the threshold, in N.
    :param k: multiplier of the baseline's robust spread (1.4826 * MAD).
    :return: ``(centre, thr)``: the per-axis median of ``base`` and the threshold in N.
    """
    centre = np.median(base, axis=0)
    d_base = deviation(base, centre)
    med = float(np.median(d_base))
    spread = 1.4826 * float(np.median(np.abs(d_base - med)))
    return centre, max(float(threshold), med + k * spread)


def first_run(above: np.ndarray, min_samples: int) -> int | None:
    """The index of the first of ``min_samples`` consecutive True values of ``above``, or None."""
    if len(above) < min_samples:
        return None  # no room for a run (np.convolve would swap its arguments, or refuse empty)
    runs = np.convolve(above.astype(np.int64), np.ones(min_samples, dtype=np.int64), mode="valid")
    hits = np.flatnonzero(runs == min_samples)
    return int(hits[0]) if len(hits) else None


def first_contact_index(
    source: Episode | np.ndarray,
    threshold: float = CONTACT_THRESHOLD_N,
    k: float = CONTACT_K,
    baseline_samples: int = BASELINE_SAMPLES,
    min_samples: int = MIN_CONTACT_SAMPLES,
) -> int | None:
    """The sample index of the first contact, detected from the force signals.

    Contact is the first of ``min_samples`` consecutive samples whose force deviation
    from the free-air baseline exceeds the threshold of :func:`contact_deviation`.

    :param source: an episode with ``fx, fy, fz``, or a (T, 3) array of those forces in N.
    :param threshold: the absolute floor of the threshold, in N.
    :param k: multiplier of the baseline's robust spread.
    :param baseline_samples: the first samples that define the free-air baseline; the
        recording must start in free air for about this long.
    :param min_samples: consecutive samples above the threshold that make a contact.
    :return: the index of the first contact sample, or None when the episode (or prefix)
        never comes into contact or holds fewer than ``baseline_samples`` samples (then
        the baseline is not final, and waiting keeps prefix and whole-episode results equal).
    """
    if min_samples < 1:
        raise ValueError(f"min_samples must be at least 1, got {min_samples}")
    d, thr = contact_deviation(source, threshold, k, baseline_samples)
    if len(d) < max(baseline_samples, min_samples):
        return None  # the baseline is not complete: a contact found now could still move
    return first_run(d > thr, min_samples)


def contact_time(episode: Episode) -> float | None:
    """When the episode first touches, on its own clock: its ``first_contact`` event (the
    simulator's), else the time of the contact :func:`first_contact_index` detects from its
    forces (recorded data), None when there is neither.
    """
    event = episode.events.get("first_contact")
    if event is not None:
        return float(event)
    if not all(c in episode.channels for c in FORCE_CHANNELS):
        return None
    index = first_contact_index(episode)
    return None if index is None else float(episode.time[index])


def synchronise(
    episode: Episode,
    threshold: float = CONTACT_THRESHOLD_N,
    k: float = CONTACT_K,
    baseline_samples: int = BASELINE_SAMPLES,
    min_samples: int = MIN_CONTACT_SAMPLES,
) -> Episode:
    """The episode cut at its detected first contact, time re-zeroed there.

    Signals, time and phases start at the contact sample; every event time is shifted by
    the same offset (an event before contact becomes negative), so events keep their
    place against the signals. ``meta["sync"]`` records ``index`` (the contact sample in the
    original recording) and ``offset_s`` (its original time): an original time is the
    new one plus ``offset_s``. A recorded ``first_contact`` event therefore reads as its
    distance to the detected contact.

    :param episode: an episode with ``fx, fy, fz``, starting in free air.
    :param threshold: see :func:`first_contact_index`.
    :param k: see :func:`first_contact_index`.
    :param baseline_samples: see :func:`first_contact_index`.
    :param min_samples: see :func:`first_contact_index`.
    :return: a new episode; the input is not modified.
    :raises ValueError: when the episode is too short for the detector, or never comes
        into contact (then with the largest deviation and the threshold it did not pass).
    """
    i = first_contact_index(episode, threshold, k, baseline_samples, min_samples)
    needed = max(baseline_samples, min_samples)
    if i is None and len(episode) < needed:
        raise ValueError(
            f"episode {episode.id}: no first contact found: it has {len(episode)} samples, "
            f"fewer than the {needed} the detector needs (baseline_samples={baseline_samples}, "
            f"min_samples={min_samples})"
        )
    if i is None:
        d, thr = contact_deviation(episode, threshold, k, baseline_samples)
        peak = float(d.max()) if len(d) else 0.0
        raise ValueError(
            f"episode {episode.id}: no first contact found: the force deviation from the "
            f"free-air baseline never exceeded {thr:.3g} N for {min_samples} samples "
            f"(largest deviation {peak:.3g} N over {len(episode)} samples)"
        )
    offset = float(episode.time[i])
    return replace(
        episode,
        signals=episode.signals[i:],
        time=episode.time[i:] - offset,
        phases=None if episode.phases is None else episode.phases[i:],
        events={name: t - offset for name, t in episode.events.items()},
        meta={**episode.meta, "sync": {"index": i, "offset_s": offset}},
    )
