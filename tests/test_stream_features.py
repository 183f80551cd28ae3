"""The process features: what they read off a screwing stream, causally, per block."""

from __future__ import annotations

import numpy as np
import pytest

from classifiers.stream_features import (
    BLOCK,
    KINEMATIC_NAMES,
    TORQUE_NAMES,
    BlockStream,
    FilterBank,
    ProcessFeatures,
    block_features,
    filter_bank,
)
from classifiers.streaming import INPUTS


def _stream(advancing: int = 6) -> np.ndarray:
    """Blocks of a made-up attempt: 5 still, 3 of backspin (-10 deg each), then forward
    10 deg a block; the collar advances 0.02 mm a block for the first ``advancing`` forward
    blocks and then stops; the torque rises by 1 N m at the 10th forward block (100 deg)."""
    channels = INPUTS["ft+kin"]
    rows = []
    rot, z = 0.0, 300.0
    for k in range(30):
        if 5 <= k < 8:
            rot -= 10.0
        elif k >= 8:
            rot += 10.0
            if k < 8 + advancing:
                z -= 0.02
        row = np.zeros(len(channels))
        row[channels.index("rotz")], row[channels.index("z")] = rot, z
        row[channels.index("mz")] = 1.0 if k >= 8 + 9 else 0.0
        rows.append(np.tile(row, (BLOCK, 1)))
    return np.vstack(rows)


def test_process_features_read_the_rise_and_the_stopped_advance():
    channels = INPUTS["ft+kin"]
    f = block_features(_stream())
    bank = FilterBank(channels)
    assert bank.process.names == TORQUE_NAMES + KINEMATIC_NAMES
    c = len(channels)
    p = np.vstack([bank.process.push(row[None, :c], f[:1, :c], slice(None)) for row in f])
    at = {name: p[-1, j] for j, name in enumerate(bank.process.names)}
    assert at["risen"] == 1.0 and at["torque_change"] == pytest.approx(1.0)
    assert at["rotation_at_rise"] == pytest.approx(100.0)  # forward degrees at the rise
    assert at["forward_rotation"] == pytest.approx(220.0)  # 22 forward blocks
    assert at["advance"] == pytest.approx(0.12)
    assert at["rotation_since_advance"] == pytest.approx(220.0 - 60.0)
    assert at["since_rise"] * 200 == pytest.approx(29 - 17)
    before = {name: p[8 + 5, j] for j, name in enumerate(bank.process.names)}
    assert before["risen"] == 0.0 and before["rotation_since_advance"] == pytest.approx(0.0)


@pytest.mark.parametrize(("advancing", "advance"), [(6, 0.0), (14, 0.04)])
def test_the_advance_up_to_the_rise_is_latched_there(advancing, advance):
    """A good mount has stopped advancing when its torque rises (6 blocks); a jam binds while
    it still advances (14): 2 blocks of 0.02 mm up to the rise."""
    channels = INPUTS["ft+kin"]
    f = block_features(_stream(advancing))
    bank = FilterBank(channels)
    c = len(channels)
    p = np.vstack([bank.process.push(row[None, :c], f[:1, :c], slice(None)) for row in f])
    names = ["advance_before_rise", "rotation_before_rise", "advance_per_degree_before_rise"]
    cols = [bank.process.names.index(n) for n in names]
    rise = 8 + 9
    assert np.all(p[:rise, cols] == 0.0)  # nothing before the rise
    expected = [advance, 20.0, advance / 20.0]
    for k in (rise, len(p) - 1):  # at the rise, and latched after it
        assert p[k, cols] == pytest.approx(expected)


def test_only_the_torque_features_without_kinematics():
    process = ProcessFeatures(INPUTS["ft"], 2)
    assert process.names == TORQUE_NAMES and process.n_features == len(TORQUE_NAMES)


def test_bank_columns_and_batch_equal_one_stream_at_a_time():
    channels = INPUTS["ft+kin"]
    a = block_features(_stream())
    b = a[:12] + 0.5
    together = filter_bank([a, b], channels)
    alone = [filter_bank([x], channels)[0] for x in (a, b)]
    assert all(np.array_equal(x, y) for x, y in zip(together, alone, strict=True))
    bank = FilterBank(channels)
    assert together[0].shape[1] == bank.width
    assert len(bank.columns("process")) == 6 * bank.process.n_features + 1
    with pytest.raises(ValueError, match="unknown features"):
        bank.columns("raw")


def _noisy(length: int, seed: int = 0, dtype=np.float32) -> np.ndarray:
    """A (length, 8) random walk: float32 samples, whose squares' sums round."""
    rng = np.random.default_rng(seed)
    return np.cumsum(rng.normal(size=(length, len(INPUTS["ft+kin"]))), axis=0).astype(dtype)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_block_features_do_not_depend_on_the_streams_memory_layout(dtype):
    """A row-major stream gives the bits a column-major one (episode_streams') gives: NumPy
    sums a block's squares in another order along a strided axis."""
    stream = _noisy(20 * BLOCK + 7, dtype=dtype)
    assert np.array_equal(block_features(np.ascontiguousarray(stream)),
                          block_features(np.asfortranarray(stream)))  # fmt: skip
    with pytest.raises(ValueError, match=r"expected a \(T, C\) stream, got shape \(5,\)"):
        block_features(np.zeros(5))


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_block_stream_gives_block_features_bit_for_bit_however_the_samples_come(dtype):
    stream = _noisy(13 * BLOCK + 11, seed=1, dtype=dtype)
    expected = block_features(stream)
    rng = np.random.default_rng(2)
    for cut in ("one", "block", "random"):
        blocks, seen, got = BlockStream(1, stream.shape[1]), 0, []
        while seen < len(stream):
            n = {"one": 1, "block": BLOCK, "random": int(rng.integers(1, 3 * BLOCK))}[cut]
            part = stream[seen : seen + n]
            for rows, features in blocks.add(part[None], np.array([len(part)]), np.zeros(1, int)):
                assert rows.tolist() == [0]
                got.append(features[0])
            seen += len(part)
        assert np.array_equal(np.array(got), expected), cut
    # streams side by side, each its own count of new samples in a shared window
    many = BlockStream(3, stream.shape[1])
    streams = [stream, _noisy(7 * BLOCK, seed=3, dtype=dtype), _noisy(BLOCK - 1, seed=4)]
    got, seen = [[] for _ in streams], np.zeros(3, int)
    while any(seen[i] < len(s) for i, s in enumerate(streams)):
        counts = np.array([min(int(rng.integers(0, 40)), len(s) - seen[i])
                           for i, s in enumerate(streams)])  # fmt: skip
        window = np.zeros((3, max(counts.max(), 1), stream.shape[1]))
        for i, s in enumerate(streams):
            if counts[i]:
                window[i, -counts[i] :] = s[seen[i] : seen[i] + counts[i]]
        for rows, features in many.add(window, counts, np.arange(3)):
            for i, f in zip(rows.tolist(), features, strict=True):
                got[i].append(f)
        seen += counts
    for g, s in zip(got, streams, strict=True):
        assert np.array_equal(np.array(g).reshape(-1, 3 * stream.shape[1]), block_features(s))
    with pytest.raises(ValueError, match=r"expected windows of shape \(m, W, 8\)"):
        many.add(np.zeros((1, 4, 6)), np.array([4]), np.array([0]))
    with pytest.raises(ValueError, match="each at most the window's 4 samples"):
        many.add(np.zeros((1, 4, 8)), np.array([5]), np.array([0]))
