"""The frame journal (`io.trajectory`): what a kill can leave — a torn last record, a flipped byte — is found
and cut off, never read as a frame; whole records read back bit for bit."""
from __future__ import annotations

import numpy as np
import pytest

from segdrop.inputs.schema import Case, Numerics
from segdrop.inputs.sweep import ResolvedCase
from segdrop.io.trajectory import TrajectoryWriter, journal_path, read_journal, whole_records
from segdrop.model.frame import DIAGNOSTICS, Frame
from segdrop.model.scene import build_scene


@pytest.fixture
def journal(tmp_path):
    case = ResolvedCase(case=Case(N0=12), numerics=Numerics(t_end=1), swept=())
    scene = build_scene(case, 0)
    writer = TrajectoryWriter(tmp_path / "seed-0.nc", case, 0, scene)
    rng = np.random.default_rng(3)
    frames = [Frame(t=0.1 * k, x=rng.normal(size=(12, 3)), v=rng.normal(size=(12, 3)),
                    diagnostics={name: float(k + j) for j, name in enumerate(DIAGNOSTICS)}) for k in range(5)]
    for frame in frames:
        writer.write(frame)
    writer.close()
    return journal_path(tmp_path / "seed-0.nc"), frames, writer.record_values


def test_whole_records_read_back_bit_for_bit(journal):
    path, frames, values = journal
    assert whole_records(path)[0] == 5
    for frame, record in zip(frames, read_journal(path, 5, values)):
        assert record[0] == frame.t
        assert np.array_equal(record[1:1 + 72].reshape(6, 12)[:3].T, frame.x)
        assert np.array_equal(record[1:1 + 72].reshape(6, 12)[3:].T, frame.v)


def test_a_torn_last_record_is_cut_off(journal):
    path, _, values = journal
    size = path.stat().st_size
    with open(path, "rb+") as handle:
        handle.truncate(size - 7)  # a kill mid-write
    count, end = whole_records(path)
    assert count == 4 and end < size - 7
    with pytest.raises(ValueError, match="4 whole frames"):
        list(read_journal(path, 5, values))


def test_a_flipped_byte_ends_the_journal_there(journal):
    path, _, _ = journal
    count, end_of_two = whole_records(path, 2)
    assert count == 2
    data = bytearray(path.read_bytes())
    data[end_of_two + 40] ^= 0x01  # inside record 2's payload: its CRC no longer matches
    path.write_bytes(bytes(data))
    assert whole_records(path)[0] == 2
