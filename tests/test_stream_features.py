"""The process features: what they read off a screwing stream, causally, per block."""

from __future__ import annotations

import numpy as np
import pytest

from classifiers.stream_features import (
    BLOCK,
    KINEMATIC_NAMES,
    TORQUE_NAMES,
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
