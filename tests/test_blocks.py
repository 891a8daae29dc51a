"""Element kinds as blocks: a Structure and a Result hold one block per kind of the registry,
the attributes ``bars``, ``bar_area``, ``bar_strain`` and the rest are views of them, and named arrays are hashed by one recipe.

Expected values are written out here: the SHA-256 recipe by hand with hashlib, strains of a
bar from ε = P/(E·A), and the shipped models' own stored hashes (written when they were made).
"""
from __future__ import annotations

import hashlib
import json

import numpy as np
import pytest

from femurbook import Structure
from femurbook.errors import FemurbookError
from femurbook.fe.elements import KINDS, Block
from femurbook.hashing import named_arrays_sha256


# ------------------------------------------------------------------ the hash recipe
def _by_hand(pairs):
    h = hashlib.sha256()
    for name, a in pairs:
        a = np.ascontiguousarray(a)
        h.update(f"{name}|{a.dtype.str}|{a.shape}|".encode() + a.tobytes())
    return h.hexdigest()


def test_named_arrays_by_hand():
    a, b = np.arange(6, dtype=np.int32).reshape(2, 3), np.array([0.5, -1.0])
    assert named_arrays_sha256([("a", a), ("b", b)]) == _by_hand([("a", a), ("b", b)])
    expect = hashlib.sha256(b"a|<i4|(2, 3)|" + a.tobytes() + b"b|<f8|(2,)|" + b.tobytes()).hexdigest()
    assert named_arrays_sha256([("a", a), ("b", b)]) == expect
    # the name, the dtype, the shape and the order each change the hash
    assert named_arrays_sha256([("b", a), ("a", b)]) != expect
    assert named_arrays_sha256([("a", a.astype(np.int64)), ("b", b)]) != expect
    assert named_arrays_sha256([("a", a.reshape(3, 2)), ("b", b)]) != expect
    assert named_arrays_sha256([("b", b), ("a", a)]) != expect


def test_one_array_fed_into_a_hash_keeps_its_dtype_unless_asked():
    from femurbook.hashing import update

    a = np.arange(3, dtype=np.int32)
    h = hashlib.sha256()
    update(h, "a", a)
    assert h.hexdigest() == hashlib.sha256(b"a|<i4|(3,)|" + a.tobytes()).hexdigest()
    h = hashlib.sha256()
    update(h, "a", a, canonical=True)
    assert h.hexdigest() == hashlib.sha256(b"a|<i8|(3,)|" + a.astype("<i8").tobytes()).hexdigest()


def test_canonical_arrays_hash_alike_whatever_their_width_or_byte_order():
    a = np.arange(6, dtype=np.int32).reshape(2, 3)
    b = np.array([0.5, -1.0], dtype=np.float32)
    canon = named_arrays_sha256([("a", a), ("b", b)], canonical=True)
    assert canon == _by_hand([("a", a.astype("<i8")), ("b", b.astype("<f8"))])
    assert canon == named_arrays_sha256([("a", a.astype(">i2")), ("b", b.astype(">f8"))], canonical=True)
    assert named_arrays_sha256([("m", np.array([True, False]))], canonical=True) == _by_hand(
        [("m", np.array([1, 0], "<i8"))])
    text = np.array(["head", "neck"])
    expect = hashlib.sha256(b"t|repr|(2,)|" + repr(["head", "neck"]).encode()).hexdigest()
    assert named_arrays_sha256([("t", text)], canonical=True) == expect


def test_a_saved_model_carries_the_recipe_hash(tmp_path):
    """A model file (the cache's, or a user's ``FemurModel.save``) stores the SHA-256 of its named
    arrays in name order by the recipe above; reading it checks that hash."""
    from femurbook.femur import FemurModel, content_hash, shipped

    m = shipped.load_shipped("coarse")
    path = m.save(tmp_path / "m.npz") or tmp_path / "m.npz"
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    stored = str(arrays.pop("content_sha256"))
    assert content_hash(arrays) == stored == _by_hand(sorted(arrays.items()))
    assert shipped.model_hash(FemurModel.load(path, require_hash=True)) == shipped.model_hash(m)


# ------------------------------------------------------------------ the registry and the blocks
def test_every_kind_declares_its_block():
    for name, cls in KINDS.items():
        assert cls.kind == name and name == f"{cls.element}s"
        b = cls.empty_block()
        assert b.conn.shape == (0, cls.nodes_per_element[0]) and b.conn.dtype == np.int64
        assert list(b.values) == list(cls.values) and all(v.shape == (0,) for v in b.values.values())
        assert "strain" in cls.results  # every kind's stimulus
    assert [k for k, c in KINDS.items() if c.adapted] == ["bars", "shells", "beams"]
    assert {k: c.values[0] for k, c in KINDS.items()} == {"bars": "area", "shells": "thickness", "beams": "radius",
                                                          "solids": "E"}
    shells = KINDS["shells"].empty_results()
    assert shells["membrane_strain"].shape == (0, 3, 3) and shells["surface_strain"]["top"].shape == (0, 3)
    assert KINDS["solids"].empty_results()["stress"].shape == (0, 6)


def test_a_structure_holds_one_block_per_kind():
    s = Structure(np.array([[0.0, 0, 0], [20.0, 0, 0], [0.0, 20, 0], [0.0, 0, 20]]))
    assert list(s.blocks) == list(KINDS) and all(len(b) == 0 for b in s.blocks.values())
    s.add_bars([[0, 3], [1, 3]], area=[2.0, 3.0], E=1000.0)
    s.add_shells([[0, 1, 2]], 1.5, E=500.0, nu=0.2)
    s.add_beams([[2, 3]], radius=0.5)
    bars = s.blocks["bars"]
    assert isinstance(bars, Block) and len(bars) == 2
    np.testing.assert_array_equal(bars.conn, [[0, 3], [1, 3]])
    assert s.bars is bars.conn and s.bar_area is bars.values["area"] and s.bar_E is bars.values["E"]
    assert bars.values["area"].tolist() == [2.0, 3.0] and bars.values["E"].tolist() == [1000.0, 1000.0]
    assert s.shell_thickness.tolist() == [1.5] and s.shell_nu.tolist() == [0.2]
    assert s.beam_radius.tolist() == [0.5] and s.beams.tolist() == [[2, 3]]
    s.set_size("bars", [4.0, 5.0])
    assert s.bar_area.tolist() == [4.0, 5.0]
    s.set_size("shells", 2.0)
    assert s.shell_thickness.tolist() == [2.0]
    with pytest.raises(FemurbookError, match=r"^no element kind 'bar'; the kinds are bars, shells, beams, solids$"):
        s.set_size("bar", 1.0)
    with pytest.raises(FemurbookError, match=r"^bar area must be"):
        s.set_size("bars", [1.0, -1.0])
    assert s.formulation() == {"dim": 3, "membrane": "opt", "bending": "dkt", "bars": 2, "shells": 1, "beams": 1}


def test_connectivity_set_by_hand_rebuilds_the_pattern():
    """A bar of 20 mm pulled by 10 N (E = 1000 MPa, A = 2 mm²): ε = P/(E A) = 0.005; given a new
    connectivity by hand (node 1 free in x only), its force N = 10/cos 45° solves the new bar."""
    s = Structure(np.array([[0.0, 0, 0], [20.0, 0, 0], [0.0, 20.0, 0]]))
    s.add_bars([[0, 1]], area=2.0, E=1000.0)
    s.fix([0])
    s.fix([1], "y z")
    s.fix([2], "all")
    s.add_load([1], [10.0, 0, 0])
    assert s.solve().bar_strain == pytest.approx([0.005], rel=1e-12)
    s.bars = np.array([[2, 1]])  # the same bar, now from node 2: along (1, -1)/√2
    r = s.solve()
    assert r.bar_strain == pytest.approx([10.0 * np.sqrt(2) / (1000.0 * 2.0)], rel=1e-12)  # N cos 45° = 10 N


def test_a_result_holds_one_block_per_kind():
    s = Structure(np.array([[0.0, 0, 0], [20.0, 0, 0], [0.0, 20.0, 0]]))
    s.add_bars([[0, 1]], area=2.0, E=1000.0)
    s.add_shells([[0, 1, 2]], 1.0)
    s.fix([0, 2])
    s.fix([1], "y z rx ry rz")
    s.add_load([1], [10.0, 0, 0])
    r = s.solve()
    assert list(r.blocks) == list(KINDS)
    assert r.bar_strain is r.blocks["bars"]["strain"] and r.bar_force is r.blocks["bars"]["force"]
    assert r.shell_strain is r.blocks["shells"]["strain"]
    assert r.beam_strain.shape == (0,) and r.solid_stress.shape == (0, 6)  # kinds it does not have
    # bar and shell in parallel along x: the one displacement strains the bar by u/L
    assert r.bar_strain[0] == pytest.approx(r.displacement[1, 0] / 20.0, rel=1e-12)
    assert r.bar_force[0] == pytest.approx(1000.0 * 2.0 * r.bar_strain[0], rel=1e-12)
    other = r.with_strains({"bars": np.array([7.0])})
    assert other.bar_strain.tolist() == [7.0] and other.bar_force is r.bar_force
    assert other.shell_strain is r.shell_strain and r.bar_strain[0] != 7.0
    with pytest.raises(FemurbookError, match=r"^no element kind 'bar'; the kinds are bars, shells, beams, solids$"):
        r.with_strains({"bar": np.array([7.0])})
    with pytest.raises(FemurbookError, match=r"^the bars' strains must have shape \(1,\), got \(2,\)$"):
        r.with_strains({"bars": np.array([7.0, 8.0])})
    r.bar_force = np.array([3.0])  # an attribute set writes its block
    assert r.blocks["bars"]["force"].tolist() == [3.0]


def test_fingerprints_tell_the_blocks_apart():
    """Every block array that shapes the run changes the fingerprint; an adapted kind's size does not."""
    from femurbook.method.checkpoint import model_fingerprint
    from femurbook.method.mechanostat import PAPER

    def tripod():
        th = np.radians([0, 120, 240])
        s = Structure(np.vstack([[0, 0, 40.0], np.column_stack([40 * np.cos(th), 40 * np.sin(th), np.zeros(3)])]))
        s.add_bars([[0, 1], [0, 2], [0, 3]], area=1.0)
        s.add_shells([[1, 2, 3]], 1.0)
        s.fix([1, 2, 3])
        s.add_load([0], [0.0, 0.0, -30.0])
        return s

    b0, s0 = np.array([3, 3, 3], np.int16), np.array([2], np.int16)
    base = model_fingerprint(tripod(), PAPER, b0, s0)
    s = tripod()
    s.set_bar_area(5.0)
    s.set_shell_thickness(3.0)
    assert model_fingerprint(s, PAPER, b0, s0) == base
    for change in (lambda s: s.bar_E.__setitem__(0, 17000.0), lambda s: s.shell_nu.__setitem__(0, 0.25),
                   lambda s: s.shell_E.__setitem__(0, 17000.0), lambda s: s.add_load([0], [1.0, 0, 0]),
                   lambda s: s.fix([0], "x")):
        s = tripod()
        change(s)
        assert model_fingerprint(s, PAPER, b0, s0) != base
    assert json.loads(json.dumps(tripod().formulation())) == {"dim": 3, "membrane": "opt", "bending": "dkt",
                                                               "bars": 3, "shells": 1}


def test_a_shear_flexible_shell_set_recovers_with_its_own_formulation():
    """ShellSet.recover hands the kernel its membrane, bending and ν: with DKMT bending and a
    general displacement its fields equal the kernel's called with them, and differ from DKT's."""
    from femurbook.fe import shells
    from femurbook.fe.elements import ShellSet

    nodes = np.array([[0.0, 0, 0], [10.0, 0, 0], [0.0, 10.0, 0], [10.0, 10.0, 1.0]])
    conn = np.array([[0, 1, 2], [1, 3, 2]])
    t = np.array([0.8, 1.2])
    u = np.random.default_rng(7).normal(size=(2, 18)) * 1e-3
    ss = ShellSet(nodes, conn, 1000.0, 0.2, t, "cst", "dkmt")
    rec = ss.recover(t, u)
    ref = shells.surface_strains(nodes[conn], t, u, "cst", bending="dkmt", nu=0.2)
    np.testing.assert_array_equal(rec["strain"], ref["max_abs_principal"])
    np.testing.assert_array_equal(rec["surface_strain"]["top"], ref["top"])
    dkt = shells.surface_strains(nodes[conn], t, u, "cst", bending="dkt", nu=0.2)
    assert not np.allclose(rec["strain"], dkt["max_abs_principal"])
    other_nu = shells.surface_strains(nodes[conn], t, u, "cst", bending="dkmt", nu=0.3)  # the kernel's default
    assert not np.allclose(rec["surface_strain"]["top"], other_nu["top"])
    np.testing.assert_array_equal(ss.recover(t, u)["strain"], rec["strain"])  # the kept geometry: the same


def test_set_size_refuses_a_kind_that_is_not_a_name():
    s = Structure(np.array([[0.0, 0, 0], [20.0, 0, 0]]))
    s.add_bars([[0, 1]], area=1.0)
    with pytest.raises(FemurbookError, match=r"^no element kind \['bars'\]; the kinds are bars, shells, beams, solids$"):
        s.set_size(["bars"], 1.0)


def test_a_run_stores_the_fingerprint_of_its_cases_and_stimulus(tmp_path):
    """A shells-only run under two load cases with the daily stimulus: the checkpoint holds the
    fingerprint of the structure, no bar sections (int16, empty), the cases as floats (given here
    as integers), "daily" and the cycles."""
    from femurbook.method.adaptation import adapt
    from femurbook.method.checkpoint import model_fingerprint
    from femurbook.method.mechanostat import PAPER

    s = Structure(np.array([[0.0, 0, 0], [20.0, 0, 0], [0.0, 20.0, 0], [20.0, 20.0, 0]]))
    s.add_shells([[0, 1, 2], [1, 3, 2]], 1.0)
    s.fix([0, 2])
    cases = np.zeros((2, 4, 6), dtype=np.int64)
    cases[0, 3, 0], cases[1, 1, 0] = 100, 50
    ck = tmp_path / "ck.npz"
    adapt(s, PAPER.replace(max_iterations=1), checkpoint=ck, progress=False, cases=cases, stimulus="daily",
          cycles=[10, 20])
    s0 = PAPER.shell_thickness.section_index(np.full(2, PAPER.initial_shell_thickness))
    expect = model_fingerprint(s, PAPER, np.zeros(0, np.int16), s0, cases.astype(float), "daily", [10.0, 20.0])
    with np.load(ck) as z:
        assert str(z["fingerprint"]) == expect
    assert model_fingerprint(s, PAPER, np.zeros(0, np.int16), s0, cases) == model_fingerprint(
        s, PAPER, np.zeros(0, np.int16), s0, cases.astype(float), "max", None)
    assert model_fingerprint(s, PAPER, np.zeros(0, np.int16), s0, cases.astype(float), "max") != expect


def test_block_attributes_can_be_set_and_say_what_they_hold():
    """Setting ``s.bar_E`` writes the block: a bar of E = 2000 instead of 1000 MPa strains half as
    much under the same 10 N (ε = P/(E A), A = 2 mm²)."""
    from femurbook.fe.result import Result

    s = Structure(np.array([[0.0, 0, 0], [20.0, 0, 0]]))
    s.add_bars([[0, 1]], area=2.0, E=1000.0)
    s.fix([0])
    s.fix([1], "y z")
    s.add_load([1], [10.0, 0, 0])
    s.bar_E = np.array([2000.0])
    assert s.blocks["bars"].values["E"].tolist() == [2000.0]
    assert s.solve().bar_strain == pytest.approx([10.0 / (2000.0 * 2.0)], rel=1e-12)
    assert Structure.bars.__doc__ == "(ne, nodes) node numbers of the bars"
    assert Structure.shell_thickness.__doc__ == "(ne,) thickness of the shells"
    assert Result.shell_membrane_strain.__doc__ == "membrane strain of the shells (see Result)"


def test_a_displacement_of_exactly_the_limit_is_still_an_answer():
    """The limit is 1e6 times the structure's size (here 20 mm): a displacement of exactly that is
    accepted, one ulp more is refused, naming the bars' smallest area and E."""
    from femurbook.fe.structure import MAX_DISPLACEMENT_RATIO

    s = Structure(np.array([[0.0, 0, 0], [20.0, 0, 0]]))
    s.add_bars([[0, 1]], area=2.0, E=1000.0)
    limit = MAX_DISPLACEMENT_RATIO * 20.0
    s._check_displacement(np.array([[0.0, 0, 0], [limit, 0, 0]]))
    with pytest.raises(FemurbookError, match=r"at node 1, .* \(smallest: bar area 2 mm², bar E 1e\+03 MPa\)$"):
        s._check_displacement(np.array([[0.0, 0, 0], [np.nextafter(limit, np.inf), 0, 0]]))
