"""The operated femur (femurbook.femur.implant): the stem's volume against its closed form, the
bonded bone–stem interface, and a solve under the paper's loads with the contact force on the
stem's head."""
import math

import numpy as np
import pytest
from scipy.spatial import cKDTree

pytest.importorskip("manifold3d", reason="the operated femur needs the implant extra (manifold3d)")

from femurbook.errors import GeometryError, ParameterError  # noqa: E402
from femurbook.fe.solids import volumes  # noqa: E402
from femurbook.femur import implant  # noqa: E402
from femurbook.femur.loads import TABLE1  # noqa: E402
from femurbook.femur.model import femur_surface  # noqa: E402


@pytest.fixture(scope="module")
def lm():
    return femur_surface()[2]


@pytest.fixture(scope="module")
def operated():
    return implant.build_operated_model()


def test_stem_closed_form_volume_is_the_limit_of_its_polygonal_solids(lm):
    """The manifold stem has sections of n sides: inscribed in the smooth stem, it lacks at most
    about twice the polygon's area deficit 1 − (n/2π)·sin(2π/n) (one per curvature direction,
    the head's sphere being curved in two), and the lack falls as 1/n²: four times per doubling."""
    V = implant.Stem().volume(lm)
    lack = []
    for n in (64, 128, 256):
        W = implant.Stem(segments=n).solid(lm).volume()
        polygon = 1.0 - n / (2 * math.pi) * math.sin(2 * math.pi / n)
        assert 0.0 < (V - W) / V < 2.0 * polygon
        lack.append(V - W)
    assert 3.5 < lack[0] / lack[1] < 4.5 and 3.5 < lack[1] / lack[2] < 4.5


def test_stem_closed_form_by_hand_for_a_plain_stem(lm):
    """A circular stem, every part by hand: frustum πL(r1² + r1r2 + r2²)/3, neck πr²ℓ with
    ℓ = offset/sin(angle), head 4πR³/3 less half the head's core 4π/3·(R³ − (R² − r²)^{3/2})."""
    s = implant.Stem(length=100.0, proximal=(8.0, 8.0), distal=(4.0, 4.0), neck_angle=130.0, offset=40.0,
                     neck_radius=5.0, head_radius=12.0)
    ell = 40.0 / math.sin(math.radians(130.0))
    by_hand = (math.pi * 100.0 * (64 + 32 + 16) / 3 + math.pi * 25 * ell + 4 * math.pi * 12**3 / 3
               - 0.5 * 4 * math.pi / 3 * (12**3 - (144 - 25) ** 1.5))
    assert s.volume(lm) == pytest.approx(by_hand, rel=1e-14)
    g = s.placement(lm)
    assert np.hypot(*(g["head"] - g["junction"])[:2]) == pytest.approx(40.0, rel=1e-12)
    assert math.degrees(math.acos(g["neck"] @ [0, 0, -1.0])) == pytest.approx(130.0, rel=1e-12)


def test_meshed_stem_volume_matches_the_closed_form(operated, lm):
    """The stem's tetrahedra fill the closed-form volume up to the chords of its re-meshed surface:
    at most the surface area times the sag h²/(8ρ) (h the stem edge, ρ the smallest radius of
    curvature of its sections), plus the polygon's own lack (previous test)."""
    stem = operated.stem
    V = stem.volume(lm)
    got = volumes(operated.nodes, operated.stem_tets).sum()
    rho = min(min(b * b / a, a * a / b) for a, b in (stem.proximal, stem.distal))
    rho = min(rho, stem.neck_radius)
    h = operated.info["stem_edge"]
    area = stem.solid(lm).surface_area()
    n = stem.segments
    bound = area * h**2 / (8 * rho) / V + 2 * (1 - n / (2 * math.pi) * math.sin(2 * math.pi / n))
    assert abs(got / V - 1) < bound
    # the default head centre is the removed head's (the femur frame's origin)
    assert np.allclose(stem.placement(lm)["head"], 0.0, atol=1e-12)


def test_bone_and_stem_share_a_conforming_interface(operated):
    """Every face of the stem's surface inside the bone is a face of the bone's mesh, node for
    node; the shared nodes lie on the stem's surface; no bar passes through the stem."""
    m = operated
    stem_faces = implant.boundary_faces(m.stem_tets)
    bone_faces = implant.boundary_faces(m.bone_tets)
    sf = {tuple(sorted(f)) for f in stem_faces.tolist()}
    bf = {tuple(sorted(f)) for f in bone_faces.tolist()}
    shared = sf & bf
    assert len(shared) > 200
    shared_nodes = np.unique(np.array(sorted(shared)))
    assert np.array_equal(shared_nodes, np.intersect1d(np.unique(m.bone_tets), np.unique(m.stem_tets)))
    assert np.array_equal(shared_nodes, m.interface)
    # no shell on the interface, the cut face and outer surface all shells: shells = bone faces − shared
    assert len(m.shells) == len(bf) - len(shared)
    assert not ({tuple(sorted(f)) for f in m.shells.tolist()} & shared)
    # interface nodes lie on the stem's surface: not deeper inside than the chordal sag, not outside
    X = m.nodes[m.interface]
    assert not m.stem.contains(X, m.landmarks, depth=0.3).any()
    assert m.stem.contains(X, m.landmarks, depth=-0.05).all()
    # the cut face carries shells: shell nodes on the osteotomy plane
    p, n = m.landmarks["osteotomy_point"], m.landmarks["osteotomy_normal"]
    on_cut = np.abs((m.nodes[np.unique(m.shells)] - p) @ n) < 1e-6
    assert on_cut.sum() > 20
    # no bar passes through a stem tetrahedron: points a tenth, a third and half way along each
    # bar (others than the builder samples), barycentric test against the 40 nearest tets
    xyz = m.nodes[m.stem_tets]
    tree = cKDTree(xyz.mean(axis=1))
    for t in (0.1, 1 / 3, 0.5):
        p = (1 - t) * m.nodes[m.bars[:, 0]] + t * m.nodes[m.bars[:, 1]]
        _, near = tree.query(p, k=40)
        T = xyz[near]  # (bars, 40, 4, 3)
        A = np.stack([T[:, :, 1] - T[:, :, 0], T[:, :, 2] - T[:, :, 0], T[:, :, 3] - T[:, :, 0]], axis=-1)
        lam = np.linalg.solve(A, (p[:, None, :] - T[:, :, 0])[..., None])[..., 0]
        inside = (lam > 1e-3).all(axis=-1) & (lam.sum(axis=-1) < 1 - 1e-3)
        assert not inside.any()
    assert m.info["bars_through_stem"] > 0  # there were bars to remove


def test_the_cut_removes_the_head_and_neck_and_keeps_the_trochanter(operated, lm):
    """No bone beyond the cut plane; the stem's head wholly beyond it; the abductor and
    iliotibial nodes on bone, lateral of the shaft axis and below the cut."""
    m = operated
    n, off = implant.cut_plane(m.osteotomy, lm)
    bone = np.unique(m.bone_tets)
    assert ((m.nodes[bone] @ n) <= off + 1e-9).all()
    head = m.stem.placement(lm)["head"]
    assert head @ n - off > m.stem.head_radius  # the whole head lies beyond the cut
    intact_bone_beyond = (femur_surface()[0] @ n > off).sum()
    assert intact_bone_beyond > 100  # the intact femur had surface there: something was removed
    for name in ("abductors", "iliotibial_band"):
        p = m.nodes[m.load_groups[name][0]]
        assert p[0] < lm["shaft_point"][0] and p @ n <= off + 1e-9


def test_operated_femur_solves_with_the_contact_force_on_the_head_and_balances(operated):
    m = operated
    jcf = m.load_groups["joint_contact"]
    assert len(jcf) == 7 and np.isin(jcf, np.unique(m.stem_tets)).all() and not np.isin(jcf, m.interface).any()
    head = m.stem.placement(m.landmarks)["head"]
    assert np.allclose(np.linalg.norm(m.nodes[jcf] - head, axis=1), m.stem.head_radius, rtol=0.02)
    assert np.allclose(m.total_load(), sum(TABLE1.values()), atol=1e-9)
    for name in ("abductors", "iliotibial_band"):  # the muscles act on bone
        assert not np.isin(m.load_groups[name], np.unique(m.stem_tets)).any()
    s = m.structure()
    assert s.formulation()["solids"] == len(m.stem_tets)
    r = s.solve()
    assert np.all(np.isfinite(r.displacement)) and np.abs(r.displacement).max() > 0
    F = np.zeros((len(m.nodes), 3))
    F[m.load_nodes] = m.load_forces
    R = r.reactions[:, :3]
    total = np.abs(m.load_forces).sum()
    assert np.abs(R.sum(axis=0) + F.sum(axis=0)).max() < 1e-9 * total
    moment = np.cross(m.nodes, R + F).sum(axis=0) + r.reactions[:, 3:].sum(axis=0)
    assert np.abs(moment).max() < 1e-9 * total * 450.0  # 450 mm: the femur's length
    assert np.all(np.isfinite(r.solid_von_mises)) and r.solid_von_mises.max() > 0
    assert np.abs(r.reactions[np.setdiff1d(np.arange(len(m.nodes)), m.fixed)]).max() == 0.0


def test_bad_stems_and_cuts_are_refused(lm):
    with pytest.raises(ParameterError, match="neck_angle"):
        implant.Stem(neck_angle=60.0)
    with pytest.raises(ParameterError, match="half-width"):
        implant.Stem(distal=(4.0, -1.0))
    with pytest.raises(ParameterError, match="head_radius"):
        implant.Stem(neck_radius=15.0, head_radius=14.0)
    with pytest.raises(ParameterError, match="angle"):
        implant.Osteotomy(angle=5.0)
    with pytest.raises(GeometryError, match="leaves the bone"):
        implant.build_operated_model(implant.Stem(distal=(16.0, 16.0), proximal=(18.0, 16.0)))


def test_bone_adapts_around_the_stem_and_the_stem_stays(operated):
    """Three mechanostat iterations of the operated femur: bars and shells re-sized, the stem's
    modulus and tetrahedra untouched; every Gruen zone holds bone, and the zones hold no more
    than the whole bone."""
    from femurbook.method.adaptation import adapt
    from femurbook.method.mechanostat import PAPER
    from femurbook.results import shielding

    s = operated.structure()
    E0, tets0 = s.solid_E.copy(), s.solids.copy()
    res = adapt(s, PAPER.replace(max_iterations=3), progress=False)
    assert res.iterations == 3
    assert np.array_equal(s.solid_E, E0) and np.array_equal(s.solids, tets0)
    assert not np.allclose(res.bar_radius, operated.bar_radius)
    assert not np.allclose(res.shell_thickness, operated.shell_thickness)
    zones = shielding.operated_zone_volumes(operated, res.bar_radius, res.shell_thickness)
    assert all(zones[z]["trabecular"] > 0 and zones[z]["cortical"] > 0 for z in shielding.ZONES)
    length = np.linalg.norm(np.diff(operated.nodes[operated.bars], axis=1)[:, 0], axis=1)
    bone = np.sum(np.pi * res.bar_radius**2 * length)
    assert sum(v["trabecular"] for v in zones.values()) <= bone * (1 + 1e-12)
    r = s.solve()
    assert np.all(np.isfinite(r.solid_strain))


def test_intact_reference_is_the_whole_femur_meshed_as_the_operated_one(operated):
    """The intact femur meshed with the operated femur's sizes: the whole femur (its volume within
    2 % of the shipped quick femur's, the same surface at the same surface edge), the paper's
    loads, and about as many nodes as the operated femur (both refined near the stem)."""
    from femurbook.femur.model import build_model
    from femurbook.femur.reference import build_intact_reference

    ref = build_intact_reference(operated.stem)
    quick = build_model(edge=9.0)
    ratio = volumes(ref.nodes, ref.tets).sum() / volumes(quick.nodes, quick.tets).sum()
    assert abs(ratio - 1) < 0.02
    assert np.allclose(ref.total_load(), sum(TABLE1.values()), atol=1e-9)
    assert 0.8 < len(ref.nodes) / len(operated.nodes) < 1.25
    assert len(ref.nodes) > 1.5 * len(quick.nodes)  # the refinement near the stem is there
    r = ref.structure().solve()
    assert np.abs(r.reactions[:, :3].sum(axis=0) + ref.total_load()).max() < 1e-9 * np.abs(ref.load_forces).sum()


_MESH_HASH = """
import hashlib, sys
import numpy as np
from femurbook.femur.implant import Osteotomy, mesh_operated, operated_surfaces, stem_points
from femurbook.femur.model import femur_surface
from femurbook.femur.stem import Stem
v, f, lm = femur_surface()
stem = Stem()
points, groups, _, _ = operated_surfaces(v, f, lm, stem, Osteotomy())
nodes, bone, tets = mesh_operated(points, groups, stem_points(stem, lm, 3.0), 9.0, 3.0)
h = hashlib.sha256(np.ascontiguousarray(nodes).tobytes())
h.update(np.ascontiguousarray(bone).tobytes()); h.update(np.ascontiguousarray(tets).tobytes())
print(len(nodes), h.hexdigest())
"""


def test_the_operated_mesh_does_not_depend_on_the_openmp_threads():
    """gmsh's mesh of the operated femur, in fresh processes with 1, 2 and 3 OpenMP threads (a
    study worker runs with one, a laptop with all its cores): the same nodes and tetrahedra."""
    import os
    import subprocess
    import sys

    out = set()
    for threads in ("1", "2", "3"):
        env = {**os.environ, "OMP_NUM_THREADS": threads}
        run = subprocess.run([sys.executable, "-c", _MESH_HASH], env=env, capture_output=True, text=True,
                             timeout=600)
        assert run.returncode == 0, run.stderr[-2000:]
        out.add(run.stdout.strip())
    assert len(out) == 1, out
