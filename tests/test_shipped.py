"""The shipped femurs (femurbook.femur.shipped): every reader gets the same model, bit for bit."""
import json
import shutil

import numpy as np
import pytest

from femurbook import femur
from femurbook.femur import shipped
from femurbook.errors import FemurbookError


@pytest.mark.parametrize("name", list(shipped.SHIPPED_EDGES))
def test_shipped_models_load_with_their_hash(name):
    entry = shipped.manifest()[name]
    m = femur.build_model(edge=shipped.SHIPPED_EDGES[name])
    assert m.info["shipped"] == name and m.info["model_hash"] == entry["hash"]
    assert (len(m.nodes), len(m.tets), len(m.bars), len(m.shells), len(m.fixed)) == (
        entry["nodes"], entry["tets"], entry["bars"], entry["shells"], entry["fixed_nodes"])
    femur.landmarks.check_ranges(m.landmarks)  # an adult femur
    femur.check_loads(m)


def test_default_and_quick_are_the_shipped_ones():
    assert femur.build_model().info["shipped"] == "paper"
    assert femur.build_model(edge=femur.QUICK_EDGE).info["shipped"] == "quick"
    # a shape variant or another edge is generated, not shipped
    assert "shipped" not in femur.build_model(edge=15.0).info


def test_a_damaged_shipped_model_is_refused(tmp_path, monkeypatch):
    for f in shipped.DATA.iterdir():
        shutil.copy(f, tmp_path / f.name)
    m = femur.FemurModel.load(tmp_path / "femur-coarse.npz")
    m.nodes[10, 2] += 1e-9  # one coordinate moved by a nanometre
    m.save(tmp_path / "femur-coarse.npz")
    monkeypatch.setattr(shipped, "DATA", tmp_path)
    monkeypatch.setattr(shipped, "MANIFEST", tmp_path / "models.json")
    with pytest.raises(FemurbookError, match="damaged"):
        shipped.load_shipped("coarse")
    (tmp_path / "femur-quick.npz").unlink()
    with pytest.raises(FemurbookError, match="missing"):
        shipped.load_shipped("quick")
    (tmp_path / "models.json").write_text("{")
    with pytest.raises(FemurbookError, match="manifest"):
        shipped.load_shipped("paper")


def test_model_hash_sees_every_array():
    m = femur.build_model(edge=12.0)
    h = shipped.model_hash(m)
    for change in (lambda x: x.bars.__setitem__((0, 1), x.bars[0, 1] + 1),
                   lambda x: x.load_forces.__setitem__((0, 0), x.load_forces[0, 0] * (1 + 1e-15)),
                   lambda x: x.landmarks.__setitem__("head_radius", x.landmarks["head_radius"] + 1e-6),
                   lambda x: x.fixed.__setitem__(0, x.fixed[1])):
        other = femur.FemurModel.load(shipped.DATA / "femur-coarse.npz")
        change(other)
        assert shipped.model_hash(other) != h


def test_last_bit_differences_do_not_reach_the_mesh(monkeypatch):
    """The surface handed to gmsh and the landmarks are the same when the arithmetic before
    them differs in the last bits, as it does between CPUs and BLAS kernels."""
    v0, f0, lm0 = femur.femur_surface(divisions=6)
    real = femur.surface.tessellate
    rng = np.random.default_rng(0)

    def noisy(*args, **kw):
        v, f = real(*args, **kw)
        return v * (1 + 4e-16 * rng.choice([-1.0, 1.0], v.shape)), f  # about one ulp

    monkeypatch.setattr(femur.surface, "tessellate", noisy)
    v1, f1, lm1 = femur.femur_surface(divisions=6)
    assert np.array_equal(f1, f0) and np.array_equal(v1, v0)
    for k in lm0:
        assert np.array_equal(np.asarray(lm1[k]), np.asarray(lm0[k])), k
    # and the grid is fine enough not to matter: 2^-10 mm
    assert np.abs(v0 - femur.landmarks.to_frame(real(divisions=6)[0], lm0)).max() <= 2 * femur.GRID


def test_quantize_is_exact_on_the_grid():
    x = np.array([0.0, 1.0, -3.25, 123.456789, 1e-4])
    q = femur.quantize(x)
    assert np.array_equal(femur.quantize(q), q)  # idempotent
    assert np.all(np.abs(q - x) <= femur.GRID / 2)
    assert np.array_equal(q / femur.GRID, np.round(q / femur.GRID))


def test_regenerated_quick_model_is_the_shipped_one():
    # gmsh builds the quick femur afresh: with the manifest's gmsh it must give the shipped
    # model bit for bit (nodes, elements, the load nodes of Table 1, supports, landmarks)
    from femurbook.femur.meshing import load_gmsh
    gmsh = load_gmsh()

    entry = shipped.manifest()["quick"]
    if gmsh.__version__ != entry["generated_with"]["gmsh"]:
        pytest.skip(f"the quick femur was generated with gmsh {entry['generated_with']['gmsh']}")
    fresh = femur.build_model(edge=femur.QUICK_EDGE, cache=False, regenerate=True)
    assert "shipped" not in fresh.info
    assert shipped.model_hash(fresh) == entry["hash"]
