"""The states file of a checkpoint (femurbook.method.states) by hand: its name, its bytes
(little-endian int16 rows), the SHA-256 of each appended block, and every refusal on reading."""
import hashlib
import json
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


# ------------------------------------------------------------------ the run's fingerprint, spelled out
def named_by_hand(pairs):
    """The recipe of a run's fingerprint, written out: SHA-256 over, for each named array in
    turn, "name|dtype|shape|" and its bytes."""
    h = hashlib.sha256()
    for name, a in pairs:
        a = np.ascontiguousarray(a)
        h.update(f"{name}|{a.dtype.str}|{a.shape}|".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def _text(d):
    return np.frombuffer(json.dumps(d, sort_keys=True).encode(), dtype=np.uint8)


def corner_frame():
    """Three bars along the edges of a 10 mm corner, one shell on its base, fixed at the origin."""
    from femurbook.fe.structure import Structure

    s = Structure(np.array([[0.0, 0, 0], [10.0, 0, 0], [0.0, 10, 0], [0.0, 0, 10]]))
    s.add_bars([[0, 1], [1, 2], [2, 3]], 1.5, E=18000.0)
    s.add_shells([[0, 1, 2]], 1.0, E=17000.0, nu=0.3)
    s.fix([0], "all")
    s.add_load([3], [0.0, 0.0, -100.0])
    return s


def test_model_fingerprint_by_hand():
    """Nodes, supports, loads, each block present (connectivity, then its values without the size of
    a kind the run re-sizes), the formulation, the parameters without max_iterations, the start
    sections; with several load cases, the cases, the stimulus and the cycles."""
    from femurbook.fe.structure import Structure
    from femurbook.method.checkpoint import model_fingerprint
    from femurbook.method.mechanostat import AdaptationParameters

    s = corner_frame()
    p = AdaptationParameters()
    d = {k: v for k, v in p.to_dict().items() if k != "max_iterations"}
    b0, s0 = np.array([3, 4, 5], np.int16), np.array([2], np.int16)
    head = [("nodes", s.nodes), ("supports", s.supports), ("loads", s.loads)]
    blocks = [("bars/conn", s.bars), ("bars/E", s.bar_E), ("shells/conn", s.shells), ("shells/E", s.shell_E),
              ("shells/nu", s.shell_nu)]
    form = {"dim": 3, "membrane": "opt", "bending": "dkt", "bars": 3, "shells": 1}
    tail = [("formulation", _text(form)), ("parameters", _text(d)), ("bar_sections0", b0), ("shell_sections0", s0)]
    fp = model_fingerprint(s, p, b0, s0)
    assert fp == named_by_hand(head + blocks + tail)
    assert model_fingerprint(s, p.replace(max_iterations=10 ** 6), b0, s0) == fp  # a stopped run resumes higher
    s.set_bar_area(9.0)  # the start sections size the bars, not the structure's own areas
    assert model_fingerprint(s, p, b0, s0) == fp
    cases = np.zeros((2, 4, 6))
    cases[1, 3, 2] = -50.0
    fpc = model_fingerprint(s, p, b0, s0, cases, "daily", [10, 20])
    tc = [("cases", cases), ("stimulus", np.frombuffer(json.dumps(["daily", [10.0, 20.0]]).encode(), np.uint8))]
    assert fpc == named_by_hand(head + blocks + tail + tc)
    # beams as trabeculae: their block, without the radius the start sections give
    sb = Structure(s.nodes)
    sb.add_beams([[0, 1], [1, 3]], radius=0.2, E=15000.0, nu=0.25)
    sb.add_shells([[0, 1, 2]], 1.0)
    headb = [("nodes", sb.nodes), ("supports", sb.supports), ("loads", sb.loads)]
    blocksb = [("shells/conn", sb.shells), ("shells/E", sb.shell_E), ("shells/nu", sb.shell_nu),
               ("beams/conn", sb.beams), ("beams/E", sb.beam_E), ("beams/nu", sb.beam_nu)]
    formb = {"dim": 3, "membrane": "opt", "bending": "dkt", "shells": 1, "beams": 2}
    tailb = [("formulation", _text(formb)), ("parameters", _text(d)), ("bar_sections0", b0[:2]),
             ("shell_sections0", s0)]
    assert model_fingerprint(sb, p, b0[:2], s0) == named_by_hand(headb + blocksb + tailb)
    # a solid is not re-sized: its E enters with its ν
    ss = Structure(s.nodes)
    ss.add_solids([[0, 1, 2, 3]], 1000.0, nu=0.3)
    ss.add_bars([[0, 1]], 1.0)
    heads = [("nodes", ss.nodes), ("supports", ss.supports), ("loads", ss.loads)]
    blockss = [("bars/conn", ss.bars), ("bars/E", ss.bar_E), ("solids/conn", ss.solids), ("solids/E", ss.solid_E),
               ("solids/nu", ss.solid_nu)]
    forms = {"dim": 3, "membrane": None, "bending": None, "bars": 1, "solids": 1, "solid_nodes": 4}
    tails = [("formulation", _text(forms)), ("parameters", _text(d)), ("bar_sections0", b0[:1]),
             ("shell_sections0", s0[:0])]
    assert model_fingerprint(ss, p, b0[:1], s0[:0]) == named_by_hand(heads + blockss + tails)


def format2_by_hand(parts, beams, params, formulation):
    """The fingerprint of checkpoint formats 1 and 2, written out: SHA-256 over, for each array in
    turn, its shape and dtype as text and its bytes; then, with beams, b"beams", shape and bytes of
    the beams, their E and nu; then the parameters (without max_iterations) and the formulation as
    JSON with sorted keys."""
    h = hashlib.sha256()
    for a in parts:
        a = np.ascontiguousarray(a)
        h.update(str(a.shape).encode() + str(a.dtype).encode())
        h.update(a.tobytes())
    for a in beams:
        a = np.ascontiguousarray(a)
        h.update(b"beams" + str(a.shape).encode() + a.tobytes())
    d = {k: v for k, v in params.items() if k != "max_iterations"}
    h.update(json.dumps(d, sort_keys=True).encode())
    h.update(json.dumps(formulation, sort_keys=True).encode())
    return h.hexdigest()


def test_fingerprint_format2_by_hand():
    from femurbook.fe.structure import Structure
    from femurbook.method.checkpoint import fingerprint_format2
    from femurbook.method.mechanostat import AdaptationParameters

    s = corner_frame()
    p = AdaptationParameters()
    b0, s0 = np.array([3, 4, 5], np.int16), np.array([2], np.int16)
    parts = (s.nodes, s.bars, s.shells, s.loads, s.supports, s.bar_E, s.shell_E, s.shell_nu, b0, s0)
    form = {"dim": 3, "bars": 3, "shells": 1, "membrane": "opt", "bending": "dkt"}
    fp = fingerprint_format2(s, p, b0, s0)
    assert fp == format2_by_hand(parts, (), p.to_dict(), form)
    cases = np.zeros((2, 4, 6))
    cases[1, 3, 2] = -50.0
    h = hashlib.sha256(fp.encode() + cases.tobytes() + str(cases.shape).encode())
    h.update(json.dumps(["max", None]).encode())
    assert fingerprint_format2(s, p, b0, s0, cases) == h.hexdigest()
    assert fingerprint_format2(s, p, b0, s0, cases.astype(np.int64).tolist()) == h.hexdigest()  # as floats
    sb = Structure(s.nodes)
    sb.add_beams([[0, 1], [1, 3]], radius=0.2, E=15000.0, nu=0.25)
    sb.add_shells([[0, 1, 2]], 1.0)
    partsb = (sb.nodes, sb.bars, sb.shells, sb.loads, sb.supports, sb.bar_E, sb.shell_E, sb.shell_nu, b0[:2], s0)
    formb = {"dim": 3, "bars": 0, "shells": 1, "membrane": "opt", "bending": "dkt", "beams": 2}
    assert fingerprint_format2(sb, p, b0[:2], s0) == format2_by_hand(partsb, (sb.beams, sb.beam_E, sb.beam_nu),
                                                                     p.to_dict(), formb)
    ss = Structure(s.nodes)
    ss.add_solids([[0, 1, 2, 3]], 1000.0, nu=0.3)
    hs = hashlib.sha256(np.array([[0, 1, 2, 3]], np.int64).tobytes() + np.array([1000.0]).tobytes()
                        + np.array([0.3]).tobytes())
    forms = {"dim": 3, "bars": 0, "shells": 0, "membrane": None, "bending": None, "solids": 1, "solid_nodes": 4,
             "solids_sha256": hs.hexdigest()}
    partss = (ss.nodes, ss.bars, ss.shells, ss.loads, ss.supports, ss.bar_E, ss.shell_E, ss.shell_nu, b0[:0], s0[:0])
    assert fingerprint_format2(ss, p, b0[:0], s0[:0]) == format2_by_hand(partss, (), p.to_dict(), forms)


# ------------------------------------------------------------------ a checkpoint written and read back
def shelled_tripod(tmp_path, iterations=2):
    """The tripod of tests/test_mutants_method.py with a shell on its fixed base: 3 bars, 1 shell."""
    from _format2_structures import tripod
    from femurbook.method.adaptation import adapt
    from femurbook.method.mechanostat import PAPER

    s = tripod()
    ck = tmp_path / "ck.npz"
    res = adapt(s, PAPER.replace(max_iterations=iterations), checkpoint=ck, progress=False)
    return ck, res


def resave(ck, **changes):
    with np.load(ck, allow_pickle=False) as z:
        data = {k: z[k] for k in z.files}
    data.update(changes)
    for k in [k for k, v in changes.items() if v is None]:
        del data[k]
    np.savez(ck, **data)


def test_checkpoint_round_trip_and_refusals(tmp_path):
    from femurbook.errors import CheckpointError
    from femurbook.method.checkpoint import _read_checkpoint, read_checkpoint

    ck, res = shelled_tripod(tmp_path)
    back, log = _read_checkpoint(ck)
    assert log is not None and log.generation == "a" and log.width == 4         # 3 bars + 1 shell
    assert back.bar_sections.shape == (3, 3) and back.shell_sections.shape == (3, 1)
    np.testing.assert_array_equal(back.bar_sections, res.bar_sections)
    np.testing.assert_array_equal(back.shell_sections, res.shell_sections)
    np.testing.assert_array_equal(back.bar_strain, res.bar_strain)
    np.testing.assert_array_equal(back.shell_strain, res.shell_strain)
    assert set(back.history) == set(res.history)
    for c in res.history:
        np.testing.assert_array_equal(back.history[c], res.history[c])
    with np.load(ck) as z:
        fp = str(z["fingerprint"])
    assert read_checkpoint(ck, fp).iterations == res.iterations                     # its own fingerprint: read

    def refused(message, fingerprint=None):
        with pytest.raises(CheckpointError) as err:
            read_checkpoint(ck, fingerprint)
        assert str(err.value) == message

    refused(f"checkpoint {ck} was written for a different model or different parameters; it was left untouched",
            "0" * 64)
    states = st.states_path(ck, "a")
    raw = bytearray(states.read_bytes())
    raw[0] ^= 1
    states.write_bytes(bytes(raw))
    refused(f"checkpoint {ck} is corrupted: its states file ck.sections-a.bin was altered")
    raw[0] ^= 1
    states.write_bytes(bytes(raw))
    # n history rows go with n or n + 1 states (3 states here): 2 rows are read, 1 row is refused
    n = len(res.history["iteration"])
    assert n == 3 and len(res.bar_sections) == 3
    resave(ck, **{f"history_{c}": np.asarray(v)[:2] for c, v in res.history.items()})
    assert read_checkpoint(ck).bar_sections.shape == (3, 3)
    resave(ck, **{f"history_{c}": np.asarray(v)[:1] for c, v in res.history.items()})
    refused(f"checkpoint {ck} is corrupted (history and states disagree in length)")
    resave(ck, bar_count=None)
    with pytest.raises(CheckpointError) as err:
        read_checkpoint(ck)
    assert str(err.value).startswith(f"checkpoint {ck} is corrupted (") and "bar_count" in str(err.value)
    other = tmp_path / "other.npz"
    np.savez(other, something=np.zeros(2))
    with pytest.raises(CheckpointError) as err:
        read_checkpoint(other)
    assert str(err.value) == f"{other} is not a femurbook adaptation checkpoint"
