"""The web book's sources: table of contents, labels, cross-references, citations, widget figures.

Fast checks on the Markdown (no build, no kernel): the build itself is `python -m femurbook book`
and the built pages are read by tests/test_book_html.py.
"""
import re
import sys

import pytest

from femurbook.pipeline import book
from femurbook.errors import FemurbookError

LABEL = re.compile(r"^\((ch\d\d[\w-]*)\)=\s*$", re.M)
REF = re.compile(r"\{(?:ref|numref)\}`(?:[^`<]*<)?([^`>]+)>?`")
CITE = re.compile(r"\{cite(?::\w+)?\}`([^`]+)`")


def _touch(folder, *names):
    for n in names:
        (folder / n).write_text("# x\n")


def test_toc_reading_order_landing_page_appendices(tmp_path):
    _touch(tmp_path, "02-b.md", "00-start.md", "01-a.md", "91-app2.md", "90-app1.md", "references.md",
           "README.md", "notes.md", "1-odd.md")
    toc = book.toc_text(tmp_path)
    files = re.findall(r"(?:root|file): (\S+)", toc)
    assert files == ["00-start", "01-a", "02-b", "90-app1", "91-app2", "references"]
    assert toc.index("caption: Appendices") < toc.index("file: 90-app1")
    assert "root: 00-start" in toc


def test_toc_without_chapter_zero_starts_at_the_first_chapter(tmp_path):
    _touch(tmp_path, "03-c.md", "01-a.md")
    toc = book.toc_text(tmp_path)
    assert "root: 01-a" in toc and "file: 03-c" in toc and "Appendices" not in toc
    assert book.write_toc(tmp_path) and not book.write_toc(tmp_path)  # written once, then current


def test_toc_of_an_empty_folder_is_an_error(tmp_path):
    with pytest.raises(FemurbookError, match="no chapters"):
        book.toc_text(tmp_path)


def _sources():
    return {p.name: p.read_text() for p in book.chapters()}


def test_every_chapter_title_has_its_label():
    for name, text in _sources().items():
        front_matter_end = text.find("\n---\n", 1) + 5 if text.startswith("---") else 0
        title = re.compile(r"^# .*$", re.M).search(text, front_matter_end)
        assert title, f"{name} has no title line"
        before = text[: title.start()].rstrip().splitlines()[-1]
        assert before == f"(ch{name[:2]})=", f"{name}: the title must be preceded by the label (ch{name[:2]})="


def test_cross_references_and_citations_resolve():
    texts = _sources()
    all_labels = [m for t in texts.values() for m in LABEL.findall(t)]
    labels = set(all_labels)
    twice = sorted(x for x in labels if all_labels.count(x) > 1)
    assert not twice, f"labels defined more than once: {twice}"
    bib = (book.BOOK / "references.bib").read_text()
    keys = set(re.findall(r"^@\w+\{([^,\s]+),", bib, re.M))
    for name, text in texts.items():
        for target in REF.findall(text):
            if target.startswith("ch"):
                assert target in labels, f"{name}: {{ref}} to unknown label {target!r}"
        for group in CITE.findall(text):
            for key in (k.strip() for k in group.split(",")):
                assert key in keys, f"{name}: {{cite}} of {key!r}, which is not in book/references.bib"
        assert not re.search(r"\bsee chapter \d", text, re.I), f"{name}: use a {{ref}} link, not 'see chapter N'"


def test_widget_outputs_follow_the_widget_tree():
    pytest.importorskip("docutils")
    sys.path.insert(0, str(book.BOOK / "_ext"))
    try:
        import femurbook_book as ext
    finally:
        sys.path.pop(0)
    state = {"state": {
        "box": {"model_name": "VBoxModel", "state": {"children": ["IPY_MODEL_slider", "IPY_MODEL_out"]}},
        "slider": {"model_name": "FloatSliderModel", "state": {}},
        "out": {"model_name": "OutputModel", "state": {"outputs": [
            {"output_type": "display_data", "data": {"image/png": "iVBORw0KGgo=", "text/plain": "<Figure>"}},
            {"output_type": "stream", "name": "stdout", "text": ["2,000 ", "µε\n"]}]}},
        "other": {"model_name": "OutputModel", "state": {"outputs": [
            {"output_type": "display_data", "data": {"image/png": "AAAA"}}]}},
    }}
    assert ext.widget_outputs(state, "box") == [("png", "iVBORw0KGgo="), ("text", "2,000 µε\n")]
    assert ext.widget_outputs(state, "missing") == []
    # femurbook.results.sliders: the figure in an Image widget (a saved buffer), its text in an HTML one
    state["state"].update({
        "live": {"model_name": "VBoxModel", "state": {"children": ["IPY_MODEL_slider", "IPY_MODEL_img", "IPY_MODEL_txt"]}},
        "img": {"model_name": "ImageModel", "state": {"format": "png"},
                "buffers": [{"path": ["value"], "encoding": "base64", "data": "iVBORw0KGgo="}]},
        "txt": {"model_name": "HTMLModel", "state": {"value": "<pre>2,000 µε &gt; 1,500 µε</pre>"}},
    })
    assert ext.widget_outputs(state, "live") == [("png", "iVBORw0KGgo="), ("text", "2,000 µε > 1,500 µε")]


def test_glue_hands_python_numbers_to_myst_nb(monkeypatch):
    import numpy as np
    import myst_nb

    from myst_nb.core.variables import format_plain_text

    got = {}
    monkeypatch.setattr(myst_nb, "glue", lambda name, value, display=True: got.update({name: (value, display)}))
    book.glue("x", np.float64(0.125))
    book.glue("n", np.int64(3))
    book.glue("s", "12,345")
    assert got == {"x": (0.125, False), "n": (3, False), "s": ("12,345", False)}
    assert type(got["x"][0]) is float and type(got["n"][0]) is int
    assert format_plain_text(repr(got["x"][0]), ".2f") == "0.12"    # what {glue:text}`x:.2f` shows
    assert format_plain_text(repr(got["s"][0]), "") == "12,345"


#: the chapters written to the web book's conventions (figures, citations, code width); the
#: chapters after them are being rewritten elsewhere and join this list when they are done
CONVERTED = book.chapters(book.BOOK)   # every chapter and appendix
#: the widest code line the book's column shows without a scroll bar (characters)
CODE_WIDTH = 88


def _code_cells(path):
    import jupytext

    return [c for c in jupytext.read(path).cells if c.cell_type == "code"]


def _before_exercises(path):
    """The chapter up to its exercises (their cells are the graded exercises' own business)."""
    import jupytext

    text = path.read_text(encoding="utf-8")
    cut = text.find("\n## Exercises")
    return jupytext.reads(text if cut < 0 else text[:cut], fmt="md:myst")


#: calls that put a picture on the page (outside a function that only defines a drawing)
DRAWING = {"plt.subplots", "plt.figure", "plt.show", "plt.imshow", "sliders", "display",
           "plots.mechanostat_zones", "plots.coronal_slice", "plots.convergence_history",
           "plots.cortical_thickness_map", "plots.study_scatter", "plots.sensitivity_ranking",
           "operated.zones_figure", "operated.slice_figure", "zones_figure", "slice_figure"}


def _draws(source):
    import ast

    def name(f):
        return f"{name(f.value)}.{f.attr}" if isinstance(f, ast.Attribute) else getattr(f, "id", "")

    def visit(node):
        if isinstance(node, (ast.FunctionDef, ast.Lambda, ast.ClassDef)):
            return False
        if isinstance(node, ast.Call) and name(node.func) in DRAWING:
            shown = node.args[0] if node.args else None          # display(Markdown(...)) is text
            if not (name(node.func) == "display" and isinstance(shown, ast.Call)
                    and name(shown.func) in ("Markdown", "HTML")):
                return True
        return any(visit(child) for child in ast.iter_child_nodes(node))

    code = "\n".join(l for l in source.split("\n") if not re.match(r"\s*(?:%%?[a-z]|!)", l))  # magics
    return visit(ast.parse(code))


@pytest.mark.parametrize("path", CONVERTED, ids=[p.name for p in CONVERTED])
def test_every_figure_cell_has_a_numbered_caption_and_alt_text(path):
    """A cell that draws (a matplotlib figure, a picture, a slider figure) carries mystnb figure
    metadata: a caption, a name fig-NN-..., unique in the book, and the image's alt text."""
    names = []
    for cell in _code_cells(path):
        if not _draws(cell.source):
            continue
        meta = cell.metadata.get("mystnb", {})
        figure, image = meta.get("figure") or {}, meta.get("image") or {}
        first = cell.source.split("\n")[0][:60]
        assert len(figure.get("caption", "")) >= 20, f"{path.name}: the cell '{first}' draws without a caption"
        assert re.fullmatch(rf"fig-{path.name[:2]}-[a-z0-9-]+", figure.get("name", "")), \
            f"{path.name}: the figure of '{first}' needs a name fig-{path.name[:2]}-what"
        assert len(image.get("alt", "")) >= 20, f"{path.name}: the figure of '{first}' has no alt text"
        names.append(figure["name"])
    assert len(names) == len(set(names)), f"{path.name}: a figure name is used twice"


@pytest.mark.parametrize("path", CONVERTED, ids=[p.name for p in CONVERTED])
def test_code_lines_fit_the_column(path):
    """No code line before the exercises is wider than the column shows (88 characters)."""
    wide = [line for cell in _before_exercises(path).cells if cell.cell_type == "code"
            for line in cell.source.split("\n") if len(line) > CODE_WIDTH]
    assert not wide, f"{path.name}: {len(wide)} code lines wider than {CODE_WIDTH} characters, e.g. {wide[0]!r}"


def test_screenshot_of_an_unbuilt_book_says_to_build_it(tmp_path):
    with pytest.raises(FemurbookError, match=r"06-femur-optimisation\.html is missing: build the book first"):
        book.screenshot(tmp_path / "shot.png", html=tmp_path)
    assert not (tmp_path / "shot.png").exists()
