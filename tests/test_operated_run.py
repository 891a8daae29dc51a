"""The shielding run (femurbook.pipeline.operated): the quick femur with the default stem and the
intact one adapted to convergence, the per-zone table against totals computed here from the
adapted sizes, and the results folder holding exactly the files it lists.

Slow: two femurs adapted to convergence (about 70 s on a free core)."""
import json

import numpy as np
import pytest

pytest.importorskip("manifold3d", reason="the operated femur needs the implant extra (manifold3d)")

from femurbook.femur.stem_spec import read_stem_spec  # noqa: E402
from femurbook.pipeline import operated  # noqa: E402
from femurbook.results.shielding import TIP_DEPTH, ZONES  # noqa: E402

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def spec():
    return read_stem_spec()


@pytest.fixture(scope="module")
def run(spec):
    return operated.shielding_run(spec, log=lambda msg: None)


def _volumes(nodes, bars, radius, shells, thickness):
    a, b = nodes[bars[:, 0]], nodes[bars[:, 1]]
    bar_v = np.pi * radius**2 * np.linalg.norm(b - a, axis=1)
    T = nodes[shells]
    shell_v = thickness * 0.5 * np.linalg.norm(np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0]), axis=1)
    return 0.5 * (a + b), bar_v, T.mean(axis=1), shell_v


def test_both_femurs_converge(run):
    assert run["operated"]["converged"] and run["intact"]["converged"]
    assert run["operated"]["iterations"] > 5 and run["intact"]["iterations"] > 5


def test_zone_sums_agree_with_totals_computed_from_the_sizes(run):
    """Zones 1-7 together hold every bone element from TIP_DEPTH below the tip upwards: in the
    operated femur all of it, in the intact one what lies below the cut and outside the stem."""
    m, q = run["models"]["operated"], run["models"]["intact"]
    ro, ri = run["results"]["operated"], run["results"]["intact"]
    g = m.stem.placement(m.landmarks)
    point, normal = m.osteotomy.plane(m.landmarks)
    table = run["table"]
    for model, res, key in ((m, ro, "operated"), (q, ri, "intact")):
        mid, bar_v, cen, shell_v = _volumes(model.nodes, model.bars, res.bar_radius, model.shells,
                                            res.shell_thickness)
        keep_b = (mid - g["tip"]) @ g["axis"] >= -TIP_DEPTH
        keep_s = (cen - g["tip"]) @ g["axis"] >= -TIP_DEPTH
        if key == "intact":
            keep_b &= ((mid - point) @ normal <= 0) & ~m.stem.contains(mid, m.landmarks)
            keep_s &= ((cen - point) @ normal <= 0) & ~m.stem.contains(cen, m.landmarks)
        trabecular, cortical = bar_v[keep_b].sum(), shell_v[keep_s].sum()
        assert sum(table[z]["trabecular"][key] for z in ZONES) == pytest.approx(trabecular, rel=1e-9)
        assert sum(table[z]["cortical"][key] for z in ZONES) == pytest.approx(cortical, rel=1e-9)
        assert run["totals"]["total"][key] == pytest.approx(trabecular + cortical, rel=1e-9)
        assert trabecular < bar_v.sum() and cortical < shell_v.sum()  # the zones leave some bone out
    tot = run["totals"]["total"]
    assert tot["change_pct"] == pytest.approx(100 * (tot["operated"] - tot["intact"]) / tot["intact"], rel=1e-12)
    for z in ZONES:
        row = table[z]["total"]
        assert row["intact"] == pytest.approx(table[z]["trabecular"]["intact"] + table[z]["cortical"]["intact"])


def test_the_calcar_and_the_trochanter_lose_bone(run):
    """Gruen zones 7 (the calcar) and 1 lose bone around a stiff bonded stem: the clinical picture
    of stress shielding (proximal loss)."""
    assert run["table"][7]["total"]["change_pct"] < 0
    assert run["table"][1]["total"]["change_pct"] < 0


def test_the_results_folder_lists_exactly_what_it_holds(run, spec, tmp_path):
    out = tmp_path / "implant"
    summary = operated.write_folder(out, spec, run)
    assert sorted(p.name for p in out.iterdir()) == sorted(summary["files"])
    data = json.loads((out / "operated.json").read_text())
    assert data["files"] == summary["files"] and data["format"] == operated.FORMAT
    for z in ZONES:
        assert data["zones"][str(z)]["total"]["operated"] == pytest.approx(run["table"][z]["total"]["operated"])
    md = (out / "results.md").read_text()
    for name in summary["files"]:
        assert name in md
    # without figures the folder and its lists shrink together
    summary = operated.write_folder(out, spec, run, make_figures=False)
    assert sorted(p.name for p in out.iterdir()) == sorted(summary["files"])
    assert "coronal_slice.png" not in (out / "results.md").read_text()
