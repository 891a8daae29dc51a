"""The chapters in Jupyter: opening and saving one changes no byte, and the notebook edition
(``femurbook notebooks``) renders where students read it: no raw MyST, solutions folded."""
import copy
import json
import re
from pathlib import Path

import jupytext
import nbformat
import pytest

from femurbook.errors import FemurbookError
from femurbook.pipeline import notebooks as nbk
from femurbook.pipeline.book import BOOK, chapters

CHAPTERS = chapters(BOOK)
IDS = [p.name for p in CHAPTERS]


def _as_jupyterlab_saves(notebook, kernel):
    """What JupyterLab holds when it saves a chapter it opened, ran and left: the started kernel's
    spec and language, cell ids, outputs, execution counts and timings, widget state."""
    nb = copy.deepcopy(notebook)
    nb.metadata["kernelspec"] = {"display_name": kernel.display_name, "language": kernel.language, "name": "python3"}
    nb.metadata["language_info"] = {"name": "python", "version": "3.12.0", "mimetype": "text/x-python",
                                    "file_extension": ".py", "pygments_lexer": "ipython3",
                                    "codemirror_mode": {"name": "ipython", "version": 3}}
    nb.metadata["widgets"] = {"application/vnd.jupyter.widget-state+json": {"state": {}, "version_major": 2}}
    for i, cell in enumerate(nb.cells):
        cell["id"] = f"cell-{i}"
        if cell.cell_type == "code":
            cell.execution_count = i + 1
            cell.outputs = [nbformat.v4.new_output("stream", name="stdout", text="ran\n")]
            cell.metadata["execution"] = {"iopub.status.busy": "2026-01-01T00:00:00.000Z"}
            cell.metadata["scrolled"] = True
            cell.metadata["trusted"] = True
    return nb


@pytest.mark.parametrize("path", CHAPTERS, ids=IDS)
def test_opening_running_and_saving_a_chapter_changes_no_byte(path):
    from jupyter_client.kernelspec import KernelSpecManager

    kernel = KernelSpecManager().get_kernel_spec("python3")
    config = nbk.jupytext_config(BOOK)
    assert config is not None, "book/jupytext.toml is not found from the chapters' folder"
    original = path.read_bytes()
    def read():
        return jupytext.reads(original.decode("utf-8"), fmt=dict(nbk.MYST), config=config)

    # read, write: the same bytes
    assert jupytext.writes(read(), fmt=dict(nbk.MYST), config=config).encode("utf-8") == original, \
        f"jupytext rewrites {path.name}: run `femurbook notebooks --normalise`"
    # read, run in the kernel a student starts, save: the same bytes
    saved = jupytext.writes(_as_jupyterlab_saves(read(), kernel), fmt=dict(nbk.MYST), config=config)
    assert saved.encode("utf-8") == original, (
        f"saving {path.name} from JupyterLab would change it (kernel {kernel.display_name!r}): "
        "run `femurbook notebooks --normalise`")


def test_jupyterlab_s_contents_manager_saves_a_chapter_byte_for_byte(tmp_path):
    """The server side of JupyterLab's save (jupytext's contents manager), on a copy of the book."""
    pytest.importorskip("jupyter_server", reason="JupyterLab is not installed (pip install -e '.[lab]')")
    from jupyter_client.kernelspec import KernelSpecManager
    from jupytext import TextFileContentsManager

    kernel = KernelSpecManager().get_kernel_spec("python3")
    (tmp_path / "book").mkdir()
    (tmp_path / "book" / "jupytext.toml").write_text((BOOK / "jupytext.toml").read_text())
    cm = TextFileContentsManager(root_dir=str(tmp_path))
    for path in CHAPTERS:
        copy_ = tmp_path / "book" / path.name
        copy_.write_bytes(path.read_bytes())
        model = cm.get(f"book/{path.name}", content=True, type="notebook")
        model["content"] = _as_jupyterlab_saves(nbformat.from_dict(model["content"]), kernel)
        cm.save(model, f"book/{path.name}")
        assert copy_.read_bytes() == path.read_bytes(), f"JupyterLab's save changes {path.name}"


def test_the_chapters_name_the_kernel_ipykernel_installs():
    from jupyter_client.kernelspec import KernelSpecManager

    kernel = KernelSpecManager().get_kernel_spec("python3")
    assert (kernel.display_name, kernel.language) == (nbk.KERNELSPEC["display_name"], nbk.KERNELSPEC["language"])


def test_normalise_puts_a_chapter_back_in_jupytext_form(tmp_path):
    chapter = CHAPTERS[1]
    (tmp_path / "jupytext.toml").write_text((BOOK / "jupytext.toml").read_text())
    text = chapter.read_text(encoding="utf-8")
    # an author's edit: no blank line after the cell options, the kernel's name of another release
    messy = re.sub(r"(:tags: \[hide-cell\]\n)\n?", r"\1", text).replace(
        nbk.KERNELSPEC["display_name"], "Python 3")
    (tmp_path / chapter.name).write_text(messy, encoding="utf-8")
    assert nbk.normalise(tmp_path, log=lambda *a: None) == [tmp_path / chapter.name]
    assert (tmp_path / chapter.name).read_text(encoding="utf-8") == text
    assert nbk.normalise(tmp_path, log=lambda *a: None) == []


# ---------------------------------------------------------------------------------------------
# the notebook edition

@pytest.fixture(scope="module")
def edition(tmp_path_factory):
    out = tmp_path_factory.mktemp("edition")
    from femurbook import cli

    assert cli.main(["notebooks", str(out)]) == 0
    return out


def _markdown(nb):
    return [c.source for c in nb.cells if c.cell_type == "markdown"]


@pytest.mark.parametrize("path", CHAPTERS, ids=IDS)
def test_the_edition_holds_no_raw_myst_and_folds_every_solution(edition, path):
    nb = nbformat.read(edition / path.with_suffix(".ipynb").name, as_version=4)
    nbformat.validate(nb)
    text = "\n".join(_markdown(nb))
    for raw in (":::{", "```{", "{cite", "{ref}", "{numref}", "{eq}", "{glue"):
        assert raw not in text, f"{path.name}: raw MyST {raw!r} in the notebook"
    assert not re.search(r"^\([\w.:-]+\)=\s*$", text, re.M), f"{path.name}: a (label)= line is left"
    chapter = path.read_text(encoding="utf-8")
    solutions = re.findall(r"^:::\{dropdown\} ([^\n]*)\n(.*?)^:::$", chapter, re.M | re.S)
    folded = re.findall(r"<details>\n<summary>(.*?)</summary>\n(.*?)</details>", text, re.S)
    assert [title for title, _ in folded] == [title for title, _ in solutions]
    for (_, body), (_, shown) in zip(solutions, folded):
        first = body.strip().splitlines()[0]
        if "{" not in first:   # a line without roles reads the same in both
            assert first in shown
    assert text.count("<details>") == text.count("</details>") == len(solutions)
    hidden = [c for c in nb.cells if c.cell_type == "code" and "hide-cell" in c.metadata.get("tags", [])]
    tagged = [t for t in re.findall(r"^:tags: \[([^\]]*)\]", chapter, re.M)
              if "hide-cell" in [x.strip() for x in t.split(",")]]
    # a cell whose options are a YAML block (a figure's caption and alt text) lists its tags there
    tagged += [t for t in re.findall(r"^tags: \[([^\]]*)\]", chapter, re.M)
               if "hide-cell" in [x.strip() for x in t.split(",")]]
    assert len(hidden) == len(tagged)
    for cell in hidden:
        assert cell.metadata["jupyter"] == {"source_hidden": True, "outputs_hidden": True}
        assert cell.metadata["collapsed"] is True


def test_citations_read_as_author_and_year(edition):
    # the entries of references.bib, read by hand: Bergmann and six co-authors 2001, Frost 2003
    intro = "\n".join(_markdown(nbformat.read(edition / "04-femur-model.ipynb", as_version=4)))
    assert "[Bergmann et al. (2001)](references.ipynb)" in intro
    assert "[(Bergmann et al., 2001)](references.ipynb)" in intro
    mech = "\n".join(_markdown(nbformat.read(edition / "05-mechanostat.ipynb", as_version=4)))
    assert "[Frost (2003)](references.ipynb)" in mech
    refs = "\n".join(_markdown(nbformat.read(edition / "references.ipynb", as_version=4)))
    assert "Frost, H. M. (2003). Bone's mechanostat: a 2003 update." in refs
    assert refs.count("\n- ") == (BOOK / "references.bib").read_text().count("\n@")


def test_cross_references_link_to_a_heading_of_the_notebook_they_name(edition):
    links = 0
    for path in CHAPTERS:
        nb = nbformat.read(edition / path.with_suffix(".ipynb").name, as_version=4)
        for target, fragment in re.findall(r"\]\(((?:\d\d-[\w-]+\.ipynb)?)(?:#((?:[^()\s]|\([^()\s]*\))*))?\)",
                                           "\n".join(_markdown(nb))):
            if not target and not fragment:
                continue
            linked = nbformat.read(edition / target, as_version=4) if target else nb
            assert (edition / (target or path.with_suffix(".ipynb").name)).is_file()
            if fragment:
                from urllib.parse import unquote

                # JupyterLab's anchor of a heading is its text with each space a dash
                headings = [re.sub(r"[`*]", "", m).replace(" ", "-")
                            for m in re.findall(r"^#+ (.*)$", "\n".join(_markdown(linked)), re.M)]
                assert unquote(fragment) in headings, (path.name, target, fragment)
            links += 1
    assert links > 50   # the chapters cross-reference each other about a hundred times


def test_a_directive_or_role_the_edition_cannot_render_is_named():
    context = {"bib": {}, "refs": {}, "notebook": "x.ipynb", "where": "99-x.md"}
    with pytest.raises(FemurbookError, match=r"99-x.md: the directive \{figure\}"):
        nbk.markdown(":::{figure} a.png\nA caption\n:::", context)
    with pytest.raises(FemurbookError, match=r"99-x.md: \{cite:t\}`nobody2000` is not in references.bib"):
        nbk.markdown("As {cite:t}`nobody2000` wrote.", context)
    with pytest.raises(FemurbookError, match=r"\{ref\}`nowhere` names no label"):
        nbk.markdown("See {ref}`nowhere`.", context)
    # code spans and fenced code keep their text
    assert nbk.markdown("Write `{ref}` roles.\n\n```\n(ch03)=\n```", context)[0] == \
        "Write `{ref}` roles.\n\n```\n(ch03)=\n```"


def test_a_notebook_you_changed_is_kept(tmp_path):
    out = tmp_path / "nb"
    nbk.edition(out, log=lambda *a: None)
    mine = out / "01-bars.ipynb"
    nb = nbformat.read(mine, as_version=4)
    nb.cells[0].source += "\n# my note"
    nbformat.write(nb, mine)
    said = []
    written = nbk.edition(out, log=said.append)
    assert mine not in written and "my note" in mine.read_text() and any("kept" in s and "01-bars" in s for s in said)
    # outputs alone are not a change of the student's: that notebook is written again
    other = out / "02-shells.ipynb"
    nb = nbformat.read(other, as_version=4)
    nb.cells[1].outputs = [nbformat.v4.new_output("stream", name="stdout", text="ran\n")]
    nbformat.write(nb, other)
    assert other in nbk.edition(out, log=lambda *a: None)
    assert mine in nbk.edition(out, force=True, log=lambda *a: None)
    assert "my note" not in mine.read_text()


def test_the_converted_bars_chapter_executes(edition):
    from nbclient import NotebookClient

    nb = nbformat.read(edition / "01-bars.ipynb", as_version=4)
    NotebookClient(nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(edition)}}).execute()
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs if o.output_type == "error"]
    assert not errors
    ran = [c for c in nb.cells if c.cell_type == "code" and "hide-cell" in c.metadata.get("tags", [])]
    assert ran and all(c.execution_count for c in ran)


# ---------------------------------------------------------------------------------------------
# the chapters' sliders

def test_sliders_draw_the_starting_figure_and_redraw_when_one_moves():
    widgets = pytest.importorskip("ipywidgets")
    import matplotlib.pyplot as plt

    from femurbook.results.sliders import sliders

    def draw(angle, long_label):
        if angle < 0:
            print("printed, not lost")
            return f"no figure for {angle:g}°"
        fig, ax = plt.subplots(figsize=(2, 2))
        ax.plot([0, 1], [0, angle / 10])
        return fig, f"angle {angle:g}°"

    a = widgets.FloatSlider(value=10, min=-30, max=30, step=5)
    b = widgets.FloatSlider(value=1, description="a label longer than ten characters")
    box = sliders(draw, angle=a, long_label=b)
    first = box.image.value
    assert first[:8] == b"\x89PNG\r\n\x1a\n" and "angle 10°" in box.text.value
    assert a.description == "angle" and b.description == "a label longer than ten characters"
    assert a.style.description_width == b.style.description_width == "initial"
    a.value = 30
    assert box.image.value != first and "angle 30°" in box.text.value
    shown = box.image.value
    a.value = -10   # a text alone: the last figure stays, the text says why
    assert box.image.value == shown and "no figure for -10°" in box.text.value
    assert "printed, not lost" in box.text.value
    assert plt.get_fignums() == []   # every figure drawn was closed (the inline backend shows none twice)
    with pytest.raises(FemurbookError, match="needs at least one control"):
        sliders(draw)
    with pytest.raises(FemurbookError, match="angle= is not a widget"):
        sliders(draw, angle=10)


_SLIDERS_CELL = '''\
import ipywidgets as widgets
import matplotlib.pyplot as plt
from femurbook.results.sliders import sliders

def draw(x=1.0):
    fig, ax = plt.subplots()
    ax.plot([0, x])
    print("drawn")
    return fig, f"x = {x}"

sliders(draw, x=widgets.FloatSlider(value=1.0, min=0, max=2));'''

_INTERACT_CELL = '''\
import ipywidgets as widgets
widgets.interact(lambda x=1.0: print(x), x=widgets.FloatSlider(value=1.0, min=0, max=2));'''


def _client_sends_on_shell(source):
    """Comm messages nbclient sends on the kernel's shell channel while it executes ``source``
    (its stand-in for an Output widget answers every output captured in one)."""
    from nbclient import NotebookClient
    from nbclient.output_widget import OutputWidget

    sent = []
    real = OutputWidget._publish_msg

    def counting(self, msg_type, *args, **kwargs):
        sent.append(msg_type)
        return real(self, msg_type, *args, **kwargs)

    nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell(source)])
    client = NotebookClient(nb, timeout=120, kernel_name="python3")
    OutputWidget._publish_msg = counting
    try:
        client.execute()
    finally:
        OutputWidget._publish_msg = real
    return sent, nb.cells[0].outputs


def test_executing_a_sliders_cell_sends_nothing_back_to_the_kernel():
    """The stall of ``jupyter execute`` on an ``interact`` cell: nbclient answers each output of an
    Output widget on the shell channel while it waits there for the cell's reply. ``sliders``
    uses no Output widget, so its cell executes without that exchange."""
    pytest.importorskip("ipywidgets")
    sent, outputs = _client_sends_on_shell(_INTERACT_CELL)
    assert sent, "interact's Output widget is answered on the shell channel (the exchange that can stall)"
    sent, outputs = _client_sends_on_shell(_SLIDERS_CELL)
    assert sent == []
    assert [o.output_type for o in outputs] == ["display_data"]   # the widget box; the print went into it
    assert "application/vnd.jupyter.widget-view+json" in outputs[0].data


def test_bad_folders_get_a_one_line_error(tmp_path, capsys):
    from femurbook import cli

    (tmp_path / "a-file").write_text("")
    assert cli.main(["notebooks", str(tmp_path / "a-file")]) == 2
    assert cli.main(["notebooks", str(tmp_path / "nb"), "--book", str(tmp_path / "nowhere")]) == 2
    assert cli.main(["notebooks", "--normalise", "--book", str(tmp_path / "nowhere")]) == 2
    assert cli.main(["notebooks", str(BOOK)]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 4 and all(line.startswith("femurbook: error: ") for line in err)
    assert "is a file, not a folder" in err[0] and "--book" in err[1] and "--book" in err[2]
    assert "the book's own folder" in err[3]


def test_the_web_book_shows_the_starting_figure_of_a_sliders_cell():
    """The web book replaces a widget by what it showed when the chapter was executed: for
    ``sliders``, the Image widget's picture and the text, as nbclient saves them."""
    pytest.importorskip("ipywidgets")
    pytest.importorskip("docutils")
    import sys

    from nbclient import NotebookClient

    sys.path.insert(0, str(BOOK / "_ext"))
    try:
        import femurbook_book as ext
    finally:
        sys.path.pop(0)
    nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell(_SLIDERS_CELL)])
    NotebookClient(nb, timeout=120, kernel_name="python3").execute()
    state = nb.metadata.widgets["application/vnd.jupyter.widget-state+json"]
    view = nb.cells[0].outputs[0].data["application/vnd.jupyter.widget-view+json"]["model_id"]
    shown = ext.widget_outputs(state, view)
    assert [kind for kind, _ in shown] == ["png", "text"]
    import base64

    assert base64.b64decode(shown[0][1])[:8] == b"\x89PNG\r\n\x1a\n"
    assert shown[1][1] == "drawn\nx = 1.0"
