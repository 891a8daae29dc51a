"""The states file of a checkpoint (femurbook.method.states) by hand: its name, its bytes
(little-endian int16 rows), the SHA-256 of each appended block, and every refusal on reading."""
import hashlib
from pathlib import Path

import numpy as np
import pytest

from femurbook.errors import FemurbookError
from femurbook.method import states as st


def le16(values):
    """Little-endian int16 bytes of ``values``, written out by hand: low byte, then high byte."""
    out = bytearray()
    for v in values:
        u = v & 0xFFFF
        out += bytes([u & 0xFF, u >> 8])
    return bytes(out)


def test_states_path_and_generations():
    cp = Path("/x/run/checkpoint.npz")
    assert st.states_path(cp, "a") == Path("/x/run/checkpoint.sections-a.bin")
    assert st.states_path(cp, "b").name == "checkpoint.sections-b.bin"
    assert st.GENERATIONS == ("a", "b") and st.DTYPE == np.dtype("<i2")


def test_generation_in_use(tmp_path):
    cp = tmp_path / "checkpoint.npz"
    assert st._generation_in_use(cp) is None                      # no index yet
    np.savez(cp, states_file=np.array("checkpoint.sections-b.bin"))
    assert st._generation_in_use(cp) == "b"
    np.savez(cp, states_file=np.array("checkpoint.sections-a.bin"))
    assert st._generation_in_use(cp) == "a"
    np.savez(cp, states_file=np.array("other.sections-a.bin"))
    assert st._generation_in_use(cp) is None                      # not this checkpoint's
    np.savez(cp, history=np.zeros(2))
    assert st._generation_in_use(cp) is None                      # an index without states
    np.savez(cp, states_file=np.array("checkpoint.sections-a.bin", dtype=object))
    assert st._generation_in_use(cp) is None                      # a pickled entry is not read
    cp.write_bytes(b"not a zip")
    assert st._generation_in_use(cp) is None                      # unreadable


def test_fresh_takes_the_generation_not_in_use(tmp_path):
    cp = tmp_path / "checkpoint.npz"
    log = st.StatesLog.fresh(str(cp), 3)
    assert log.generation == "a" and log.width == 3 and log.blocks == [] and log.hashes == [] and log.rows == 0
    assert isinstance(log.checkpoint, Path)
    np.savez(cp, states_file=np.array("checkpoint.sections-a.bin"))
    assert st.StatesLog.fresh(cp, 3).generation == "b"
    np.savez(cp, states_file=np.array("checkpoint.sections-b.bin"))
    assert st.StatesLog.fresh(cp, 3).generation == "a"


def test_append_writes_rows_and_hashes_by_hand(tmp_path):
    cp = tmp_path / "checkpoint.npz"
    log = st.StatesLog.fresh(cp, 3)
    log.append(np.zeros((0, 3), int))
    assert not log.path.exists() and log.blocks == []              # nothing for no rows
    empty = log.index()                                            # no block yet: still ints and hashes
    assert empty["states_blocks"].dtype == np.int64 and empty["states_hashes"].dtype == np.dtype("U64")
    assert empty["states_blocks"].size == 0 and empty["states_hashes"].size == 0
    log.append(np.array([[1, 2, 3]]))
    log.append(np.array([[4, 5, -6], [7, 8, 300]]))
    first, second = le16([1, 2, 3]), le16([4, 5, -6, 7, 8, 300])
    assert log.path.read_bytes() == first + second                 # 300 = 0x012C: bytes 2C 01
    assert log.blocks == [1, 2] and log.rows == 3 and type(log.rows) is int
    assert log.hashes == [hashlib.sha256(first).hexdigest(), hashlib.sha256(second).hexdigest()]
    idx = log.index()
    assert str(idx["states_file"]) == "checkpoint.sections-a.bin"
    assert idx["states_blocks"].dtype == np.int64 and idx["states_blocks"].tolist() == [1, 2]
    assert idx["states_hashes"].dtype == np.dtype("U64") and idx["states_hashes"].tolist() == log.hashes
    assert int(idx["states_width"]) == 3 and sorted(idx) == ["states_blocks", "states_file", "states_hashes",
                                                             "states_width"]
    # rows written after the last index are dropped by the next append (the kill between two writes)
    with open(log.path, "ab") as fh:
        fh.write(le16([9, 9, 9]))
    log.append(np.array([[0, -1, 2]]))
    assert log.path.read_bytes() == first + second + le16([0, -1, 2])


def test_read_round_trip_and_refusals(tmp_path):
    cp = tmp_path / "checkpoint.npz"
    log = st.StatesLog.fresh(cp, 2)
    log.append(np.array([[1, -2]]))
    log.append(np.array([[3, 4], [5, 32767]]))
    again, s = st.StatesLog.read(cp, log.index())
    assert s.dtype == np.int16 and s.tolist() == [[1, -2], [3, 4], [5, 32767]]
    assert again.generation == "a" and again.width == 2 and again.blocks == [1, 2] and again.hashes == log.hashes
    # only the rows the index counts are read
    first = dict(states_file="checkpoint.sections-a.bin", states_width=2, states_blocks=[1],
                 states_hashes=[log.hashes[0]])
    assert st.StatesLog.read(cp, first)[1].tolist() == [[1, -2]]

    def refused(message, data, error=FemurbookError):
        with pytest.raises(error) as err:
            st.StatesLog.read(cp, data, error=error) if error is not FemurbookError else st.StatesLog.read(cp, data)
        assert str(err.value) == message

    good = log.index()
    refused(f"checkpoint {cp} names an unknown states file 'other.bin'", dict(good, states_file=np.array("other.bin")))
    refused(f"checkpoint {cp} is incomplete: its states file checkpoint.sections-a.bin is shorter than its index",
            dict(good, states_blocks=np.array([1, 3])))
    refused(f"checkpoint {cp} is incomplete: its states file checkpoint.sections-a.bin is shorter than its index",
            dict(good, states_hashes=np.array(log.hashes[:1])))
    refused(f"checkpoint {cp} is corrupted: its states file checkpoint.sections-a.bin was altered",
            dict(good, states_hashes=np.array([log.hashes[1], log.hashes[1]])))
    refused(f"checkpoint {cp} is corrupted: its states file checkpoint.sections-a.bin was altered",
            dict(good, states_hashes=np.array([log.hashes[0], log.hashes[0]])))
    refused(f"checkpoint {cp} is incomplete: its states file checkpoint.sections-b.bin is missing",
            dict(good, states_file=np.array("checkpoint.sections-b.bin")))
    refused(f"checkpoint {cp} names an unknown states file 'x'", dict(good, states_file="x"), error=ValueError)


def test_remove_other(tmp_path):
    cp = tmp_path / "checkpoint.npz"
    b = st.states_path(cp, "b")
    b.write_bytes(b"old")
    log = st.StatesLog(cp, "a", 2)
    log.remove_other()
    assert not b.exists()
    log.remove_other()                                             # nothing to remove: no error
    a = st.states_path(cp, "a")
    a.write_bytes(b"old")
    st.StatesLog(cp, "b", 2).remove_other()
    assert not a.exists()
