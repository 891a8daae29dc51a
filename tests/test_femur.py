"""The base model of the femur: loads, supports, balance, save/load, exports, CalculiX."""
import shutil
import subprocess

import numpy as np
import pytest

from _cache import own_cache
from femurbook import femur
from femurbook.errors import FemurbookError, GeometryError, ParameterError
from femurbook.method.network import knn_bars

EDGE = 12.0  # coarse: a few seconds


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    with own_cache(tmp_path_factory.mktemp("cache")) as d:
        yield d


@pytest.fixture(scope="module")
def model(cache):
    return femur.build_model(edge=EDGE)


@pytest.fixture(scope="module")
def result(model):
    return model.structure().solve()


def test_elements_follow_the_paper(model):
    n = len(model.nodes)
    assert np.array_equal(model.bars, knn_bars(model.nodes, 16))  # all nodes, surface included
    t = model.tets  # shells = the boundary faces of the tet mesh (faces used by one tet only)
    faces = np.sort(np.concatenate([t[:, [0, 1, 2]], t[:, [0, 1, 3]], t[:, [0, 2, 3]], t[:, [1, 2, 3]]]), axis=1)
    u, c = np.unique(faces, axis=0, return_counts=True)
    assert np.array_equal(u[c == 1], np.unique(np.sort(model.shells, axis=1), axis=0))
    assert np.all(np.bincount(model.bars.ravel(), minlength=n) >= 16)
    assert np.all(model.bar_radius == 0.1) and np.all(model.shell_thickness == 0.1)
    assert model.E == 18000.0 and model.nu == 0.3


def test_loads_sum_to_table1_and_sit_where_the_paper_puts_them(model):
    assert np.allclose(model.total_load(), [-92.0, 0.0, -1895.0])
    lm, x = model.landmarks, model.nodes
    jcf = model.load_groups["joint_contact"]
    assert len(jcf) == 7 and np.all(np.isin(jcf, model.shells))
    r = np.linalg.norm(x[jcf], axis=1)
    assert np.all(np.abs(r - lm["head_radius"]) < 2.0)  # on the head surface
    u = femur.TABLE1["joint_contact"] / np.linalg.norm(femur.TABLE1["joint_contact"])
    # the contact patch is centred on the line of action, on the side the force comes from
    patch = x[jcf].mean(axis=0)
    assert np.linalg.norm(np.cross(patch, u)) < 0.5 * EDGE and patch @ u < 0
    (abd,), (itb,) = model.load_groups["abductors"], model.load_groups["iliotibial_band"]
    assert x[abd][0] < lm["shaft_point"][0] and x[itb][0] < x[abd][0]  # lateral, ITB most lateral
    prox = x[model.shells.ravel()]
    lateral = prox[(prox[:, 0] < lm["shaft_point"][0]) & (prox[:, 2] > -0.25 * lm["length"])]
    assert x[abd][2] == lateral[:, 2].max()  # superior tip of the greater trochanter


def test_supports_and_balance(model, result):
    z = model.nodes[:, 2]
    fixed = model.fixed
    assert np.array_equal(fixed, np.flatnonzero(z < z.min() + femur.FIX_DISTANCE))
    assert len(fixed) >= 10
    assert np.all(result.displacement[fixed] == 0)
    R = result.reactions
    assert np.allclose(R[:, :3].sum(axis=0), -model.total_load(), atol=1e-6 * 2500)
    # moments about the origin balance too
    f = np.zeros((len(model.nodes), 3))
    np.add.at(f, model.load_nodes, model.load_forces)
    m = np.cross(model.nodes, f + R[:, :3]).sum(axis=0) + R[:, 3:].sum(axis=0)
    assert np.abs(m).max() < 1e-6 * 2500 * 450
    assert result.residual < 1e-8


def test_save_load_and_cache(model, tmp_path, cache):
    p = model.save(tmp_path / "m.npz")
    back = femur.FemurModel.load(p)
    for k in ("nodes", "bars", "shells", "fixed", "load_nodes", "load_forces", "tets"):
        assert np.array_equal(getattr(back, k), getattr(model, k))
    assert back.landmarks["neck_shaft_angle"] == model.landmarks["neck_shaft_angle"]
    again = femur.build_model(edge=EDGE)
    assert again.info["cached"] and np.array_equal(again.bars, model.bars)
    from femurbook.femur.meshing import load_gmsh
    gmsh = load_gmsh()

    from femurbook.femur import shipped

    assert model.info["shipped"] == "coarse" and model.info["model_hash"] == shipped.model_hash(back)
    fresh = femur.build_model(edge=EDGE, cache=False, regenerate=True)  # the generator, not the package data
    assert not fresh.info["cached"] and "shipped" not in fresh.info
    made_with = shipped.manifest()["coarse"]["generated_with"]["gmsh"]
    if gmsh.__version__ != made_with:  # the checks above have passed; only the bit-for-bit rebuild needs that gmsh
        pytest.skip(f"the coarse femur was generated with gmsh {made_with}, this is gmsh {gmsh.__version__}")
    assert shipped.model_hash(fresh) == model.info["model_hash"]  # it rebuilds the shipped femur exactly


def test_cache_key_covers_every_module_that_builds_the_model():
    # every femurbook module reachable from model.py's names shapes the built model, except
    # these (errors, files, the bar-area helper): editing any other must change the cache key
    import sys
    import types

    from femurbook.femur import cache, model as femur_model

    not_building = {"femurbook.errors", "femurbook.io", "femurbook.method.mechanostat",
                    "femurbook.femur.cache", "femurbook.femur.export"}
    seen, todo = set(), [femur_model]
    while todo:
        mod = todo.pop()
        if mod.__name__ in seen:
            continue
        seen.add(mod.__name__)
        for v in vars(mod).values():
            name = v.__name__ if isinstance(v, types.ModuleType) else getattr(v, "__module__", None)
            if isinstance(name, str) and name.startswith("femurbook.") and name not in not_building:
                todo.append(sys.modules[name])
    assert {"femurbook.femur.loads", "femurbook.femur.landmarks", "femurbook.method.network"} <= seen
    assert seen <= set(cache.MODEL_SOURCES)


def test_vtu_export(model, tmp_path):
    import meshio

    m = meshio.read(model.to_vtu(tmp_path / "m.vtu"))
    assert len(m.points) == len(model.nodes)
    assert sum(len(c.data) for c in m.cells) == len(model.bars) + len(model.shells)


@pytest.mark.parametrize("kw, err, word", [
    ({"edge": -1.0}, ParameterError, "positive"),
    ({"edge": 50.0}, ParameterError, "coarse"),
    ({"edge": 0.4}, ParameterError, "nodes"),
    ({"modes": {1: 3.5}}, FemurbookError, "3 SD"),
    ({"modes": {2: float("nan")}}, FemurbookError, "finite"),
    ({"units": "furlong"}, GeometryError, "units"),
    ({"side": "middle"}, GeometryError, "side"),
    ({"surface": "/no/such/femur.stl"}, GeometryError, "no surface"),
])
def test_bad_input_is_refused_before_meshing(kw, err, word, cache):
    with pytest.raises(err, match=word):
        femur.build_model(**kw)


def test_shape_variant_is_pure_and_moves_the_femur():
    a = femur.shape_variant(0.0, 0.0)
    b = femur.shape_variant(0.0, 0.0)
    assert np.array_equal(a["vertices"], b["vertices"])
    c = femur.shape_variant(2.0, 0.0)
    assert abs(c["length"] - a["length"]) > 5.0  # the first mode changes size
    for k in ("neck_shaft_angle", "anteversion"):
        lo, hi = femur.landmarks.ADULT_RANGES[k]
        assert lo <= a[k] <= hi


@pytest.mark.skipif(shutil.which("ccx") is None, reason="CalculiX (ccx) not installed")
def test_bars_agree_with_calculix(tmp_path, cache):
    # CalculiX expands T3D2 into 3D elements joined by translational knots; for a
    # pin-jointed network it must reproduce the truss solution.  Shells are not
    # compared: CalculiX's S3 (expanded) locks.
    m = femur.build_model(edge=15.0)
    ours = m.structure(shells=False).solve().displacement
    m.to_inp(tmp_path / "bars.inp", shells=False)
    u = _ccx_displacements(tmp_path, "bars", len(ours))
    assert np.abs(u - ours).max() < 1e-5 * np.abs(ours).max()  # ccx prints 7 digits


def test_imported_right_femur_in_metres_gives_the_same_model(tmp_path, cache):
    from femurbook.femur import surface

    v, f = femur.femur_surface()[:2]  # already in the femur frame; the import must find it again
    v_body = v @ np.array([[0.0, 1, 0], [-1, 0, 0], [0, 0, 1]]).T + [300.0, 20.0, 900.0]
    path = tmp_path / "right.stl"
    surface.write_surface(path, v_body * [-1, 1, 1] / 1000.0, f[:, ::-1])  # a right femur, metres
    imported = femur.build_model(edge=15.0, surface=path, units="m", side="right")
    default = femur.build_model(edge=15.0)
    for k in ("neck_shaft_angle", "anteversion", "head_diameter", "length"):
        assert imported.landmarks[k] == pytest.approx(default.landmarks[k], abs=0.05)
    assert imported.info["nodes"] == pytest.approx(default.info["nodes"], rel=0.05)
    assert np.allclose(imported.total_load(), default.total_load())
    with pytest.raises(ParameterError, match="imported"):
        femur.build_model(surface=path, units="m", modes={1: 1.0})


def test_shape_mode_model(cache):
    base = femur.build_model(edge=15.0)
    short = femur.build_model(edge=15.0, modes={1: 2.0})
    assert short.landmarks["length"] < base.landmarks["length"] - 20  # mode 1 is mostly size
    femur.landmarks.check_ranges(short.landmarks)
    assert np.allclose(short.total_load(), base.total_load())
    assert femur.build_model(edge=15.0, modes={1: 0.0}).info["cached"]  # b = 0 is the mean model


@pytest.mark.skipif(shutil.which("ccx") is None, reason="CalculiX (ccx) not installed")
def test_full_deck_runs_in_calculix(tmp_path, cache):
    # bars and S3 shells, supports and loads: CalculiX must read and solve the deck.
    # Its expanded S3 elements are far stiffer than our flat shells (about 2.6 x at
    # this mesh), so displacements are not compared; CalculiX 2.20 has no US3.
    m = femur.build_model(edge=20.0)
    text = m.to_inp(tmp_path / "full.inp").read_text()
    assert text.count("*SOLID SECTION") >= 1 and "TYPE=S3" in text and "TYPE=T3D2" in text
    run = subprocess.run(["ccx", "-i", "full"], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0 and "*ERROR" not in run.stdout
    rows = [l.split() for l in (tmp_path / "full.dat").read_text().splitlines()]
    assert sum(len(r) == 4 and r[0].isdigit() for r in rows) >= len(m.nodes)


@pytest.mark.skipif(shutil.which("ccx") is None, reason="CalculiX (ccx) not installed")
def test_adapted_model_deck_keeps_removed_bars_removed(tmp_path, cache):
    # after a few iterations many bars are removed (near-zero radius); the deck must
    # give them the near-zero section, not the minimum one, and CalculiX must then
    # agree with our bar solve of the adapted sizes
    import dataclasses

    from femurbook.method.adaptation import adapt
    from femurbook.method.mechanostat import PAPER

    m = femur.build_model(edge=12.0)
    res = adapt(m.structure(), PAPER.replace(max_iterations=6), progress=False)
    adapted = dataclasses.replace(m, bar_radius=res.bar_radius, shell_thickness=res.shell_thickness)
    removed = int(np.count_nonzero(res.bar_radius < PAPER.bar_radius.minimum))
    assert removed > 0.1 * len(m.bars)
    text = adapted.to_inp(tmp_path / "adapted.inp", shells=False).read_text()
    sets = text.split("*ELEMENT, TYPE=T3D2, ELSET=")[1:]
    nz = [block for block in sets if block.startswith("BARNZ")]
    assert len(nz) == 1
    assert sum(1 for line in nz[0].splitlines()[1:] if line.count(",") == 2 and line[0].isdigit()) == removed
    s = adapted.structure(shells=False)
    ours = s.solve().displacement
    u = _ccx_displacements(tmp_path, "adapted", len(ours))
    assert np.abs(u - ours).max() < 1e-5 * np.abs(ours).max()  # ccx prints 7 digits


def _ccx_displacements(folder, job, n_nodes):
    """Run CalculiX on ``folder/job.inp``; the (n, 3) nodal displacements it prints (7 digits)."""
    subprocess.run(["ccx", "-i", job], cwd=folder, check=True, capture_output=True, timeout=300)
    u = np.zeros((n_nodes, 3))
    for line in (folder / f"{job}.dat").read_text().splitlines():
        parts = line.split()
        if len(parts) == 4 and parts[0].isdigit() and int(parts[0]) <= n_nodes:
            u[int(parts[0]) - 1] = [float(p) for p in parts[1:]]
    return u
