"""3D rendering off screen: geometry of the tubes and cuts, pictures that are not blank and
that change with the state, the animation, the widget viewer, and a machine without OpenGL."""
import os

import numpy as np
import pytest

from _toy_femur import ToyFemur
from femurbook.results import opengl, render, report, scene, viewer
from femurbook.errors import FemurbookError
from femurbook.method.adaptation import adapt
from femurbook.method.mechanostat import NEAR_ZERO, PAPER

SIZE = (160, 200)  # (width, height) of a test picture, px


@pytest.fixture(scope="module")
def gl():
    reason = opengl.unavailable()
    assert reason is None, f"off-screen rendering must work in CI: {reason}"


@pytest.fixture(scope="module")
def toy_run():
    model = ToyFemur()
    result = adapt(model.structure(), PAPER.replace(max_iterations=6), model.bar_radius, model.shell_thickness,
                   progress=False)
    return model, result


def _read(path):
    """All frames of an image file as an (n, h, w, 3) uint8 array."""
    from PIL import Image, ImageSequence

    with Image.open(path) as im:
        return np.stack([np.asarray(f.convert("RGB")) for f in ImageSequence.Iterator(im)])


def _foreground(img):
    """Fraction of pixels that are not the white background."""
    return float(np.any(img != 255, axis=2).mean())


# ------------------------------------------------------------------ geometry (no OpenGL needed beyond PyVista)
def test_tubes_are_prisms_of_the_bar_radius(gl):
    nodes = np.array([[0.0, 0, 0], [10.0, 0, 0], [0, 0, 5.0], [3.0, 4.0, 5.0]])
    bars = np.array([[0, 1], [2, 3]])
    r = np.array([0.5, 1.25])
    mesh = scene.tubes(nodes, bars, r, n_sides=8)
    assert mesh.n_cells == 2 * 8 and mesh.n_points == 2 * 2 * 8
    pts = np.asarray(mesh.points).reshape(2, 2, 8, 3)
    for b, (i, j) in enumerate(bars):
        a, c = nodes[i], nodes[j]
        d = (c - a) / np.linalg.norm(c - a)
        for end, centre in ((0, a), (1, c)):
            off = pts[b, end] - centre
            np.testing.assert_allclose(off @ d, 0.0, atol=1e-12)                  # ring square to the bar
            np.testing.assert_allclose(np.linalg.norm(off, axis=1), r[b], rtol=1e-12)  # at the bar's radius
    np.testing.assert_array_equal(mesh.cell_data["radius_mm"], np.repeat(r, 8))


def test_coronal_cut_keeps_the_posterior_half(gl, toy_run):
    model, result = toy_run
    sc = scene.Scene(model.nodes, model.bars, model.shells, model.landmarks, view="coronal", region="whole",
                      window_size=SIZE)
    c, n = scene.cut_plane(model.landmarks)
    mid = 0.5 * (model.nodes[model.bars[:, 0]] + model.nodes[model.bars[:, 1]])
    side = (mid - c) @ n
    np.testing.assert_array_equal(sc.bar_sel, np.flatnonzero(side <= 0))
    assert 0.3 < len(sc.bar_sel) / len(model.bars) < 0.7
    sc.close()


# ------------------------------------------------------------------ pictures
def test_render_has_the_size_asked_and_is_not_blank(gl, toy_run, tmp_path):
    model, result = toy_run
    img = render.render_result(model, result, -1, path=tmp_path / "f.png", panel=SIZE, region="whole")
    assert img.shape == (SIZE[1], 4 * SIZE[0], 3) and img.dtype == np.uint8
    np.testing.assert_array_equal(_read(tmp_path / "f.png")[0], img)
    for k in range(4):  # every view shows the femur, none fills the frame
        frac = _foreground(img[:, k * SIZE[0]:(k + 1) * SIZE[0]])
        assert 0.05 < frac < 0.9, (scene.VIEWS, k, frac)


def test_base_and_converged_states_look_different(gl, toy_run):
    model, result = toy_run
    assert result.iterations >= 2
    with scene.Scene(model.nodes, model.bars, model.shells, model.landmarks, view="coronal", region="whole",
                      window_size=SIZE, scalar_bars=False, minimum="faint") as sc:
        base = sc.set_state(result.bar_sections[0], result.shell_sections[0]).image()
        shown0 = dict(sc.shown)
        last = sc.set_state(result.bar_sections[-1], result.shell_sections[-1]).image()
        shown1 = dict(sc.shown)
        again = sc.set_state(result.bar_sections[0], result.shell_sections[0]).image()
    # state 0: every bar at the minimum section, drawn faint; converged: tubes, removed bars hidden
    assert shown0["tubes"] == 0 and shown1["tubes"] > 0
    kept = result.bar_sections[-1][sc.bar_sel]
    assert shown1["tubes"] == np.count_nonzero(kept > 0) and shown1["faint"] == np.count_nonzero(kept == 0)
    changed = np.any(base != last, axis=2).mean()
    assert changed > 0.02, changed
    np.testing.assert_array_equal(base, again)  # the same state draws the same picture


def test_bad_arguments_are_clear(gl, toy_run):
    model, result = toy_run
    with pytest.raises(FemurbookError, match="unknown view"):
        scene.Scene(model.nodes, model.bars, view="lateral-oblique")
    with pytest.raises(FemurbookError, match="cut must be"):
        scene.Scene(model.nodes, model.bars, cut="sagittal")
    with pytest.raises(FemurbookError, match="refer to node"):
        scene.Scene(model.nodes[:10], model.bars)
    with scene.Scene(model.nodes, model.bars, window_size=SIZE) as sc:
        with pytest.raises(FemurbookError, match="entries for"):
            sc.set_state(result.bar_sections[-1][:-1])
    with pytest.raises(FemurbookError, match="GIF"):
        render.animation(model, result, "movie.mp4")


def test_animation_has_one_frame_per_state(gl, toy_run, tmp_path):
    model, result = toy_run
    path = render.animation(model, result, tmp_path / "a.gif", window_size=SIZE, region="whole")
    frames = _read(path)
    assert frames.shape[:3] == (len(result.bar_sections), SIZE[1], SIZE[0])
    assert np.any(frames[0] != frames[-1])
    assert path.stat().st_size < 2e6


def test_widget_viewer_turns_the_femur(gl, toy_run):
    pytest.importorskip("ipywidgets")
    model, result = toy_run
    v = viewer.interactive(model.nodes, model.bars, result.bar_sections[-1], model.shells, result.shell_sections[-1],
                           model.landmarks, backend="widget", window_size=SIZE, region="whole")
    first = v.image.value
    assert first[:8] == b"\x89PNG\r\n\x1a\n"
    v.turn.value = 90
    assert v.image.value != first
    v.view.value = "head"
    assert v.scene.view == "head" and v.image.value != first
    v.close()


def test_every_view_of_the_widget_viewer_changes_the_picture(gl, toy_run):
    """From the coronal slab, each view in turn draws another picture (the coronal view's camera
    is the anterior one: it differs by its cut, which the view brings with it)."""
    pytest.importorskip("ipywidgets")
    model, result = toy_run
    v = viewer.interactive(model.nodes, model.bars, result.bar_sections[-1], model.shells, result.shell_sections[-1],
                           model.landmarks, backend="widget", view="coronal", cut="slab", window_size=SIZE,
                           region="whole")
    seen = [v.image.value]
    for name in ("anterior", "coronal", "medial", "head", "anterior"):
        v.view.value = name
        assert v.image.value != seen[-1], f"switching to the {name} view left the picture unchanged"
        seen.append(v.image.value)
    assert v.cut.value == "default"
    v.cut.value = "slab"   # a cut chosen after the view still applies
    assert v.scene.cut == "slab" and v.image.value != seen[-1]
    v.close()


# ------------------------------------------------------------------ no OpenGL
def _no_gl_libraries(tmp_path):
    """A library folder that shadows every OpenGL, EGL and OSMesa library with an empty file:
    a test render in a process that searches it first finds no OpenGL at all."""
    d = tmp_path / "no-gl"
    d.mkdir()
    for name in ("libEGL.so.1", "libEGL.so", "libOSMesa.so.8", "libOSMesa.so.6", "libOSMesa.so", "libGL.so.1",
                 "libGL.so", "libGLX.so.0", "libGLX.so", "libOpenGL.so.0", "libOpenGL.so", "libX11.so.6"):
        (d / name).write_bytes(b"")
    return d


@pytest.mark.skipif(not os.uname().sysname == "Linux", reason="library search paths are Linux's")
def test_missing_opengl_is_reported_and_the_run_still_finishes(tmp_path, monkeypatch, toy_run):
    import femurbook.pipeline.run as pipeline_run

    monkeypatch.setenv("LD_LIBRARY_PATH", str(_no_gl_libraries(tmp_path)))
    monkeypatch.setattr(opengl, "_ANSWER", ())
    reason = opengl.unavailable()
    assert reason and reason.startswith("no usable OpenGL") and "libosmesa6" in reason and "\n" not in reason
    with pytest.raises(opengl.RenderUnavailable, match="3D rendering is not available"):
        scene.Scene(np.zeros((2, 3)), np.array([[0, 1]]))
    lines = []
    model, _ = toy_run
    monkeypatch.setattr(pipeline_run, "build_femur", lambda edge=None, quick=False: model)
    s = pipeline_run.run_femur(tmp_path / "res", progress=False, max_iter=2, log=lines.append)
    said = [ln for ln in lines if "3D" in ln]
    assert len(said) == 1 and "skipped" in said[0] and reason in said[0]
    assert s["render_3d"] == {"files": [], "skipped": reason}
    assert not (tmp_path / "res" / report.PICTURE).exists()
    assert "no 3D files" in (tmp_path / "res" / "results.md").read_text()
    assert (tmp_path / "res" / "fig5_coronal_slices.png").exists()  # the rest of the run is complete


def test_missing_pyvista_is_reported(monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "pyvista", None)
    monkeypatch.setattr(opengl, "_ANSWER", ())
    assert "PyVista is not installed" in opengl.unavailable()


def test_run_writes_the_picture_and_the_animation(gl, tmp_path, monkeypatch, toy_run):
    import femurbook.pipeline.run as pipeline_run

    model, _ = toy_run
    monkeypatch.setattr(pipeline_run, "build_femur", lambda edge=None, quick=False: model)
    s = pipeline_run.run_femur(tmp_path / "res", progress=False, max_iter=3, log=lambda *a: None)
    out = tmp_path / "res"
    info = s["render_3d"]
    assert info["skipped"] is None and info["files"] == [report.PICTURE, report.ANIMATION]
    assert len(_read(out / report.ANIMATION)) == s["iterations"] + 1 == info["animation_frames"]
    picture = _read(out / report.PICTURE)[0]
    assert picture.shape[1] == 4 * picture.shape[0] * 480 // 600 and _foreground(picture) > 0.05
    md = (out / "results.md").read_text()
    assert f"`{report.PICTURE}`" in md and f"`{report.ANIMATION}`" in md
    for f in out.iterdir():   # the picture alone marks the folder as a run's
        if f.name != report.PICTURE:
            f.unlink()
    with pytest.raises(pipeline_run.FemurbookError, match="already holds"):
        pipeline_run.prepare_folder(out)


def test_nothing_drawn_is_cut_by_the_camera(gl, toy_run):
    # the camera's near and far planes must hold every node of the region, whatever the state
    model, result = toy_run
    for view in scene.VIEWS:
        with scene.Scene(model.nodes, model.bars, model.shells, model.landmarks, view=view, region="whole",
                          window_size=SIZE, loads=render.loads_of(model)) as sc:   # the arrows come first
            for state in (0, -1):
                sc.set_state(result.bar_sections[state], result.shell_sections[state]).image()
                cam = sc.plotter.camera
                pos, focal = np.array(cam.position), np.array(cam.focal_point)
                d = (model.nodes - pos) @ ((focal - pos) / np.linalg.norm(focal - pos))
                near, far = cam.clipping_range
                assert near <= d.min() and d.max() <= far, (view, state, near, far, d.min(), d.max())


def test_a_scene_redrawn_for_another_state_draws_what_a_fresh_scene_draws(gl, toy_run):
    # the scene keeps its tube geometry, its cortex surface and its window from state to state:
    # that must not show in the picture
    model, result = toy_run
    kw = dict(view="coronal", region="whole", window_size=SIZE, loads=render.loads_of(model), fixed=model.fixed,
              params=result.params)
    with scene.Scene(model.nodes, model.bars, model.shells, model.landmarks, **kw) as sc:
        sc.set_state(result.bar_sections[0], result.shell_sections[0]).image()
        redrawn = sc.set_state(result.bar_sections[-1], result.shell_sections[-1]).image()
    with scene.Scene(model.nodes, model.bars, model.shells, model.landmarks, **kw) as sc:
        fresh = sc.set_state(result.bar_sections[-1], result.shell_sections[-1]).image()
    np.testing.assert_array_equal(redrawn, fresh)


def test_the_probe_started_early_says_what_a_probe_on_demand_says(gl, monkeypatch):
    monkeypatch.setattr(opengl, "_ANSWER", ())
    probe = opengl.start_probe()
    assert probe.running                      # running in the background, held by the caller
    early = opengl.unavailable(probe)
    assert not probe.running and not opengl.start_probe().running  # answered: nothing more is started
    assert early == opengl.unavailable(refresh=True) is None


def test_results_md_comes_before_the_3d_files_names_them_once_drawn_and_says_when_drawing_failed(
        gl, tmp_path, monkeypatch, toy_run):
    import json

    from femurbook.pipeline.run import run_femur

    model, _ = toy_run
    out = tmp_path / "res"
    seen = {}

    def picture(*a, **k):
        seen["results.md"] = (out / "results.md").read_text()  # written already, naming neither file
        return render.render_result(*a, **k)

    def broken(*a, **k):
        raise RuntimeError("the GPU went away\nand more")

    monkeypatch.setattr(report, "render_result", picture)
    monkeypatch.setattr(report, "animation", broken)
    s = run_femur(out, model=model, progress=False, max_iter=2, log=lambda *a: None)
    # a results folder names no file it does not hold: the two are announced in words only
    assert report.ANIMATION not in seen["results.md"] and report.PICTURE not in seen["results.md"]
    assert "still being drawn when this file was written: the 3D picture and the animation" in seen["results.md"]
    assert s["render_3d"] == {"files": [report.PICTURE], "skipped": "RuntimeError: the GPU went away"}
    assert json.loads((out / "summary.json").read_text())["render_3d"] == s["render_3d"]
    md = (out / "results.md").read_text()   # re-written: the picture, and why there is no animation
    assert f"`{report.PICTURE}`" in md and f"`{report.ANIMATION}`" not in md
    assert "no 3D files: RuntimeError: the GPU went away" in md
    assert s["time_split_s"]["render_3d"] > 0 and (out / report.PICTURE).exists()


# ------------------------------------------------------------------ the trabecular groups: bars by the sign of their strain
def test_groups_scene_shows_each_bar_in_the_group_of_its_sign(gl):
    """Six bars in the coronal plane y = 0 (the head centre at the origin, shaft along z), one far
    outside the slab; strains and radii chosen so that each rule decides one bar."""
    nodes = np.array([[0.0, 0, 0], [0, 0, -20], [5, 0, 0], [5, 0, -20], [10, 0, 0], [10, 0, -20],
                      [-5, 0, 0], [-5, 0, -20], [-10, 0, 0], [-10, 0, -20], [0, 30, 0], [0, 30, -20]])
    bars = np.arange(12).reshape(6, 2)
    lm = {"head_centre": np.zeros(3), "head_radius": 23.0, "shaft_axis": np.array([0.0, 0, 1])}
    r = np.array([1.0, 1.0, 0.1, 1.0, 1.0, 1.0])           # bar 2 below the 0.25 mm drawn
    eps = np.array([2e-3, -1e-3, 3e-3, -5e-4, 1e-12, 2e-3])  # bar 4: no sign (below the tie); bar 5: outside the slab
    sections = PAPER.bar_radius.section_index(r)
    with scene.Scene(nodes, bars, None, lm, view="coronal", cut="slab", width=8.0, region="whole",
                     colour="sign", min_radius=0.25, window_size=SIZE) as sc:
        img = sc.set_state(sections, bar_strain=eps).image()
    assert sc.shown == {"tension": 1, "compression": 2}     # bars 0 | 1 and 3
    red = np.all(img == np.array([0xc0, 0x39, 0x2b]), axis=2) | (
        (img[..., 0].astype(int) - img[..., 2].astype(int)) > 60)
    blue = (img[..., 2].astype(int) - img[..., 0].astype(int)) > 60
    assert red.any() and blue.any()                        # both groups drawn, in their two colours


def test_groups_needs_the_strains(gl):
    nodes = np.array([[0.0, 0, 0], [0, 0, -20]])
    with scene.Scene(nodes, np.array([[0, 1]]), None, {}, view="coronal", cut="slab", colour="sign",
                     region="whole", window_size=SIZE) as sc:
        with pytest.raises(FemurbookError, match="needs the bars' strains"):
            sc.set_state(np.array([10]))
    with pytest.raises(FemurbookError, match="colour must be 'radius' or 'sign'"):
        scene.Scene(nodes, np.array([[0, 1]]), view="coronal", colour="tension", window_size=SIZE)


# ------------------------------------------------------------------ text as the reader sees it
def test_font_size_keeps_text_at_its_shown_height():
    """By hand: a picture twice as wide as it is shown needs text twice as large; one shown at
    its own size or larger (not enlarged by the page) keeps the shown size."""
    assert scene.font_size(1600, 800, 12) == 24
    assert scene.font_size(1920, 800, 12) == 29   # 12 * 2.4 = 28.8, rounded up
    assert scene.font_size(800, 800, 12) == scene.font_size(400, 800, 12) == 12
    assert scene.font_size(900, 760, 16) == 19    # 16 * 900 / 760 = 18.9
    with pytest.raises(FemurbookError, match="positive px"):
        scene.font_size(0, 800)


def _black_runs(img):
    """(first row, height) of each run of rows holding black text pixels, top to bottom."""
    rows = np.flatnonzero(np.all(img < 40, axis=2).any(axis=1))
    if not len(rows):
        return []
    breaks = np.flatnonzero(np.diff(rows) > 1)
    starts, ends = np.r_[rows[0], rows[breaks + 1]], np.r_[rows[breaks], rows[-1]]
    return list(zip(starts, ends - starts + 1))


@pytest.mark.parametrize("picture_width", [320, 640])
def test_colour_bar_labels_are_legible_as_shown(gl, toy_run, picture_width):
    """The cortex colour bar's labels (digits, black) measured in the picture: shown 160 px wide,
    a 320 px picture is halved and a 640 px one quartered, and the digits are still at least
    0.6 of the 12 px label size high (a digit is about 0.7 of its font size), so the text of the
    wider picture is twice as tall in its own pixels."""
    model, result = toy_run
    with scene.Scene(model.nodes, model.bars, model.shells, model.landmarks, view="anterior", region="whole",
                     window_size=(320, 400), picture_width=picture_width, shown_width=160,
                     params=result.params) as sc:
        img = sc.set_state(result.bar_sections[-1], result.shell_sections[-1]).image()
        key = int(np.ceil(sc._key_height())) + 8
    label_px = scene.font_size(picture_width, 160, scene.LABEL_TEXT)
    assert label_px == 12 * picture_width // 160
    bottom = img[-key:]                             # the cortex bar: bar, its digits, its title
    runs = _black_runs(bottom[:, :int(0.97 * 320)])
    assert len(runs) >= 2, runs                     # the digits, then the title below them
    digits = runs[0][1]
    shown = digits * 160 / picture_width
    assert shown >= 0.6 * scene.LABEL_TEXT, (digits, shown)
    assert 0.55 * label_px <= digits <= 0.85 * label_px, (digits, label_px)
