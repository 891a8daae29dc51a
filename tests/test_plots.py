"""The 2D figures read their thresholds from the run's parameters."""
import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402

from femurbook.method.mechanostat import PAPER  # noqa: E402
from femurbook.method.sections import SizeLimits  # noqa: E402
from femurbook.results import plots  # noqa: E402


def _bar_segments(fig):
    """The bars of a slice (drawn above the cortex, zorder 2, one path per line width): their
    segments and the width of each."""
    (ax,) = fig.axes
    paths = [p for p in ax.patches if p.get_zorder() == 2]
    segs = [p.get_path().vertices.reshape(-1, 2, 2) for p in paths]
    widths = [np.full(len(s), p.get_linewidth()) for s, p in zip(segs, paths)]
    return (np.concatenate(segs) if segs else np.zeros((0, 2, 2))), (np.concatenate(widths) if widths else [])


def test_coronal_slice_draws_the_effective_bars_of_the_run_parameters():
    # a run with a fine minimum (0.02 mm, below the paper's 0.1) and its near-zero radius at 1/100 of it
    params = PAPER.replace(bar_radius=SizeLimits(0.02, 2.0, 256, near_zero=0.02 / 100), initial_bar_radius=0.02)
    nodes = np.array([[0.0, 0, 0], [10, 0, 0], [0, 0, 10], [10, 0, 10], [5, 0, 20]])
    bars = np.array([[0, 1], [2, 3], [0, 2], [3, 4]])
    radius = np.array([0.0002, 0.02, 1.0, 2.0])    # removed, at this run's minimum, and two larger
    fig = plots.coronal_slice(nodes, bars, radius, params=params)
    segs, widths = _bar_segments(fig)
    assert len(segs) == 3                            # all but the removed bar
    assert not any(np.allclose(np.sort(sg[:, 0]), [0.0, 10.0]) and np.allclose(sg[:, 1], 0.0) for sg in segs)
    # widths scale with r / the parameters' maximum radius: the 2 mm bar is drawn 0.15 + 3·1 wide
    assert max(widths) == 0.15 + 3.0
    plt.close(fig)
    # under the paper's limits 0.02 mm lies below the smallest section: not an effective bar
    fig = plots.coronal_slice(nodes, bars, radius)
    assert len(_bar_segments(fig)[0]) == 2
    plt.close(fig)


def _pixels(draw):
    fig, ax = plt.subplots(figsize=(3, 3), dpi=100)
    draw(ax)
    ax.set_xlim(0, 10)
    ax.set_ylim(0, 10)
    ax.set_axis_off()
    fig.canvas.draw()
    img = np.asarray(fig.canvas.buffer_rgba())[..., :3].astype(int)
    plt.close(fig)
    return img


def test_slice_segments_draw_what_a_line_collection_of_the_segments_draws():
    from matplotlib.collections import LineCollection

    rng = np.random.default_rng(3)
    segs = rng.uniform(0, 10, (400, 2, 2))
    size = np.sort(rng.integers(1, 6, 400)).astype(float)   # five sections, drawn small to large
    widths, grey = 0.3 + 0.5 * size, 0.85 - 0.15 * size
    colours = np.repeat(grey[:, None], 3, axis=1)
    lines = _pixels(lambda ax: ax.add_collection(LineCollection(segs, colors=colours, linewidths=widths,
                                                                capstyle="butt")))
    paths = _pixels(lambda ax: plots._segments(ax, segs, widths, colours, zorder=2))
    # the same picture: only the antialiased edges where two segments of one section cross differ
    # (one path is covered once, two lines are blended twice)
    differ = np.any(lines != paths, axis=2)
    assert differ.mean() < 0.06 and np.abs(lines - paths).mean() < 1.0, (differ.mean(), np.abs(lines - paths).mean())
    assert np.any(lines != 255)


# ---------------------------------------------------------------- figures made for the book's column
#: the web book's text column (px) and the resolution the chapters' figures are drawn at (dpi):
#: a figure wider than the column is shrunk, and so are its fonts
BOOK_COLUMN_PX, BOOK_DPI = 800, 100
#: the smallest text a reader of the column can read comfortably (pt at the figure's natural size)
SMALLEST_READABLE_PT = 9


def _history(n=12):
    it = np.arange(n)
    fall = np.exp(-it / 3.0)
    return {"iteration": it, "effective_bars": 5000 + 3000 * fall, "trabecular_volume_mm3": 2e4 + 1e4 * fall,
            "cortical_volume_mm3": 1e5 - 5e4 * fall, "bars_unchanged": 1 - 0.5 * fall,
            "shells_unchanged": 1 - 0.4 * fall, "effective_change": 0.2 * fall + 1e-4,
            "bar_strain_p05": np.full(n, 3e-4), "bar_strain_p50": 1.2e-3 + 1e-2 * fall,
            "bar_strain_p95": np.full(n, 2e-3), "shell_strain_p50": np.full(n, 1.3e-3)}


def _book_figures():
    """The package's figures, each drawn from a small input of its kind."""
    rng = np.random.default_rng(0)
    nodes = np.array([[0, 0, 0], [10, 0, 0], [0, 10, 0], [0, 0, 40]], float)
    shells = np.array([[0, 1, 2], [0, 1, 3], [1, 2, 3], [0, 2, 3]])
    rows = [{"state": "done", "target": t, "edge": e, "out": t * e + rng.normal()}
            for t in (1000, 1250, 1500) for e in (4.0, 5.0)]
    src = [{"output": o, "factor": f, "src": v} for o, f, v in
           (("trabecular_volume_mm3", "target", 0.8), ("trabecular_volume_mm3", "edge", -0.3),
            ("bvtv.10", "target", 0.5), ("bvtv.10", "edge", 0.1))]
    block = np.array([[0, 0, 0], [10, 0, 0], [10, 0, 30], [0, 0, 30]], float)
    return {"mechanostat_zones": plots.mechanostat_zones(),
            "coronal_slice": plots.coronal_slice(block, np.array([[0, 2], [1, 3], [0, 1]]), np.full(3, 0.5)),
            "convergence_history": plots.convergence_history(_history(), paper={"effective_bars": 6000}),
            "cortical_thickness_map": plots.cortical_thickness_map(nodes, shells, np.array([0.5, 1, 2, 3])),
            "study_scatter": plots.study_scatter(rows, ["target", "edge"], ["out"]),
            "sensitivity_ranking": plots.sensitivity_ranking(src)}


def test_the_package_s_figures_fit_the_book_s_column_with_readable_labelled_text():
    """No figure wider than the column at the book's resolution; every text at 9 pt or more and
    inside the picture (none cut at an edge); every axis with tick labels names what it shows."""
    figures = _book_figures()
    try:
        for name, fig in figures.items():
            fig.set_dpi(BOOK_DPI)
            fig.canvas.draw()
            renderer = fig.canvas.get_renderer()
            width_px = fig.get_size_inches()[0] * BOOK_DPI
            assert width_px <= BOOK_COLUMN_PX, f"{name}: {width_px:.0f} px wide, the column is {BOOK_COLUMN_PX}"
            for text in fig.findobj(matplotlib.text.Text):
                if text.get_visible() and text.get_text().strip():
                    assert text.get_fontsize() >= SMALLEST_READABLE_PT, \
                        f"{name}: {text.get_text()!r} at {text.get_fontsize():.1f} pt"
            drawn, page = fig.get_tightbbox(renderer), fig.bbox_inches   # what is drawn, in inches
            assert drawn.x0 >= -0.02 and drawn.y0 >= -0.02 and drawn.x1 <= page.x1 + 0.02 \
                and drawn.y1 <= page.y1 + 0.02, f"{name}: something is drawn off the figure ({drawn})"
            for ax in fig.axes:
                if not ax.axison or ax.get_label() == "<colorbar>":
                    continue
                if any(t.get_text() for t in ax.get_xticklabels()) and ax.get_xlabel() == "":
                    # a shared x axis is named once, under the bottom row
                    assert not ax.get_subplotspec() or not ax.get_subplotspec().is_last_row() , \
                        f"{name}: an x axis without a label"
                if any(t.get_text() for t in ax.get_yticklabels()) and not ax.get_ylabel():
                    # a row of panels sharing what they show is named once, at its left
                    row = [a for a in fig.axes if a.get_subplotspec() and ax.get_subplotspec()
                           and a.get_subplotspec().rowspan == ax.get_subplotspec().rowspan]
                    assert any(a.get_ylabel() for a in row), f"{name}: a y axis without a label"
    finally:
        for fig in figures.values():
            plt.close(fig)


def test_a_strain_label_near_the_right_edge_is_drawn_inside_the_axes():
    """Figure 4's fracture strain (25,000 µε, near the end of the axis) keeps its label in the axes."""
    fig = plots.mechanostat_zones()
    try:
        fig.canvas.draw()
        ax = fig.axes[0]
        (label,) = [t for t in ax.texts if t.get_text().strip().startswith("fracture")]
        assert label.get_window_extent().x1 <= ax.get_window_extent().x1 + 1
    finally:
        plt.close(fig)
