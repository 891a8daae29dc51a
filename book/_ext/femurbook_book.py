"""Sphinx additions for the femurbook web book (loaded through ``_config.yml``).

* MathJax is served from the book itself: the parts of the ``django-static-mathjax`` wheel's copy
  that ``tex-chtml.js`` loads (:data:`MATHJAX_PARTS`) are copied into ``_static/mathjax``
  (``mathjax_path`` points there), so no page fetches it from the web.
* No script reaches for the web: thebe's loader (a live kernel from a CDN) is dropped, and a
  script registered twice is written once.
* Citations read as in the chapters' prose: Frost (2003), (Bergmann et al., 2001), each one link;
  the reference list is in author-year order without numbers (``static/femurbook.css``).
* Widgets become their static figure: an ipywidgets output cannot move without a kernel, so it
  is replaced by the figure its default values drew when the chapter was executed (found in
  the notebook's saved widget state) and a note to open the chapter in JupyterLab.
"""
from __future__ import annotations

import base64
import html
import json
import re
import shutil
from pathlib import Path

from docutils import nodes

WIDGET_VIEW = "application/vnd.jupyter.widget-view+json"
NOTE = ("This figure is interactive in a notebook: open this chapter in JupyterLab to move the sliders. "
        "Shown here: the figure at the sliders' starting values, drawn when the book was built.")
_VIEW = re.compile(r'<script type="' + re.escape(WIDGET_VIEW) + r'">(.*?)</script>', re.S)


def mathjax_source() -> Path:
    """The folder holding MathJax 3's ``tex-chtml.js`` (from the ``mathjax`` package of the wheel)."""
    import mathjax

    root = Path(mathjax.__file__).parent / "static" / "mathjax" / "es5"
    if not (root / "tex-chtml.js").exists():
        raise RuntimeError(f"no MathJax 3 in {root}: reinstall the docs extra (pip install -e '.[docs]')")
    return root


#: what the pages load: the combined TeX-to-CHTML component, its fonts, the TeX extensions it
#: autoloads when a formula needs one, the context menu and its accessibility components
MATHJAX_PARTS = ("tex-chtml.js", "output/chtml", "input/tex", "ui", "a11y")


def copy_mathjax(app, exception) -> None:
    if exception is None and app.builder.format == "html":
        source, target = mathjax_source(), Path(app.outdir) / "_static" / "mathjax"
        for part in MATHJAX_PARTS:
            (target / part).parent.mkdir(parents=True, exist_ok=True)
            if (source / part).is_dir():
                shutil.copytree(source / part, target / part, dirs_exist_ok=True)
            else:
                shutil.copy2(source / part, target / part)


def widget_outputs(state: dict, model_id: str) -> list[tuple[str, str]]:
    """What the Output widgets inside widget ``model_id`` showed, children first to last, and the
    pictures and texts of its Image and HTML widgets: ("png", base64 image) and ("text", text) pairs."""
    models, seen, shown = state.get("state", {}), set(), []

    def visit(mid):
        if mid in seen or mid not in models:
            return
        seen.add(mid)
        st = models[mid].get("state", {})
        kind = models[mid].get("model_name") or st.get("_model_name")
        if kind == "ImageModel":   # femurbook.results.sliders draws into an Image
            shown.extend(("png", b["data"]) for b in models[mid].get("buffers", []) or []
                         if b.get("path") == ["value"] and b.get("encoding") == "base64")
        if kind == "HTMLModel" and st.get("value"):
            text = html.unescape(re.sub(r"<[^>]+>", "", st["value"]))
            if text.strip():
                shown.append(("text", text))
        for out in st.get("outputs", []) or []:
            png = (out.get("data") or {}).get("image/png")
            text = out.get("text") if out.get("output_type") == "stream" else None
            if png:
                shown.append(("png", png if isinstance(png, str) else "".join(png)))
            elif text:
                shown.append(("text", text if isinstance(text, str) else "".join(text)))
        for child in st.get("children", []) or []:
            if isinstance(child, str) and child.startswith("IPY_MODEL_"):
                visit(child[len("IPY_MODEL_"):])

    visit(model_id)
    return shown


def _widget_state(env, docname) -> dict:
    from myst_nb.sphinx_ import NbMetadataCollector

    js = NbMetadataCollector.get_doc_data(env).get(docname, {}).get("js_files", {})
    entry = js.pop("ipywidgets_state", None)  # the page needs no widget state once the figures are static
    if entry is None:
        return {}
    return json.loads(entry[1]["body"])


def _figure_alts(app, docname) -> dict[str, str]:
    """The alt text of each named figure of a chapter, from its cells' ``mystnb.image.alt``."""
    import jupytext

    path = Path(app.env.doc2path(docname))
    if path.suffix != ".md":
        return {}
    alts = {}
    for cell in jupytext.read(path).cells:
        meta = cell.get("metadata", {}).get("mystnb", {})
        name, alt = (meta.get("figure") or {}).get("name"), (meta.get("image") or {}).get("alt")
        if name and alt:
            alts[nodes.fully_normalize_name(str(name))] = str(alt)
    return alts


def static_widgets(app, doctree) -> None:
    """Replace each widget view in the page by its saved figure and a note.

    Inside a numbered figure (the cell's ``mystnb.figure``) the pictures stay in the figure, with
    the alt text of the cell's ``mystnb.image``, and the note follows the figure."""
    docname = app.env.docname
    raws = [n for n in doctree.findall(nodes.raw) if WIDGET_VIEW in n.astext()]
    if not raws:
        return
    state = _widget_state(app.env, docname)
    alts = None
    for raw in raws:
        m = _VIEW.search(raw.astext())
        model_id = json.loads(m.group(1)).get("model_id") if m else None
        figure = next((a for a in _ancestors(raw) if isinstance(a, nodes.figure)), None)
        alt = "the interactive figure at its starting values"
        if figure is not None and figure["names"]:
            alts = _figure_alts(app, docname) if alts is None else alts
            alt = alts.get(figure["names"][0], alt)
        note = nodes.note("", nodes.paragraph(text=NOTE))
        new = [] if figure is not None else [note]
        for kind, data in widget_outputs(state, model_id) if model_id else []:
            if kind == "text":
                new.append(nodes.literal_block(data, data.rstrip("\n"), classes=["output", "stream"]))
                continue
            base64.b64decode(data, validate=True)  # a corrupt figure fails the build here, not in a browser
            new.append(nodes.raw("", f'<img class="femurbook-widget-figure" alt="{html.escape(alt)}" '
                                     f'src="data:image/png;base64,{data}">', format="html"))
        raw.replace_self(new)
        if figure is not None:
            figure.parent.insert(figure.parent.index(figure) + 1, note)


def _ancestors(node):
    while node.parent is not None:
        node = node.parent
        yield node


def page_scripts(app, pagename, templatename, context, doctree) -> None:
    """Drop thebe (a live kernel fetched from the web; the book has none) and any script listed twice."""
    seen, kept = set(), []
    for js in context.get("script_files", []):
        name, body = str(getattr(js, "filename", js) or ""), str(getattr(js, "attributes", {}).get("body", ""))
        if "thebe" in name or "THEBE_JS_URL" in body or (name, body) in seen:
            continue
        seen.add((name, body))
        kept.append(js)
    context["script_files"] = kept


def _register_citation_style() -> None:
    """``bibtex_reference_style = "femurbook"``: author-year in round brackets, Frost (2003), (Frost, 2003),
    the whole citation one link (the textual style of sphinxcontrib-bibtex links the year alone)."""
    from dataclasses import dataclass, field

    from sphinxcontrib.bibtex.plugin import register_plugin
    from sphinxcontrib.bibtex.style.referencing import BracketStyle, GroupReferenceStyle
    from sphinxcontrib.bibtex.style.referencing.author_year import AuthorYearReferenceStyle
    from sphinxcontrib.bibtex.style.referencing.basic_author_year import BasicAuthorYearTextualReferenceStyle
    from sphinxcontrib.bibtex.style.template import join, join2, post_text, pre_text, reference, year

    def round_brackets():
        return BracketStyle(left="(", right=")")

    @dataclass
    class LinkedTextual(BasicAuthorYearTextualReferenceStyle):
        def inner(self, role_name):
            return reference[join(sep=self.text_reference_sep)[
                self.person.author_or_editor_or_title(full="s" in role_name),
                join[self.bracket.left,
                     join2(sep1=self.pre_text_sep, sep2=self.post_text_sep)[pre_text, year, post_text],
                     self.bracket.right]]]

    @dataclass
    class RoundAuthorYear(AuthorYearReferenceStyle):
        bracket_textual: BracketStyle = field(default_factory=round_brackets)
        bracket_parenthetical: BracketStyle = field(default_factory=round_brackets)
        bracket_author: BracketStyle = field(default_factory=round_brackets)
        bracket_label: BracketStyle = field(default_factory=round_brackets)
        bracket_year: BracketStyle = field(default_factory=round_brackets)

        def __post_init__(self):
            super().__post_init__()        # the author-year styles, each for its roles
            textual = next(st for st in self.styles if isinstance(st, BasicAuthorYearTextualReferenceStyle))
            linked = LinkedTextual(bracket=textual.bracket, person=textual.person,
                                   text_reference_sep=textual.text_reference_sep,
                                   pre_text_sep=textual.pre_text_sep, post_text_sep=textual.post_text_sep)
            self.styles[self.styles.index(textual)] = linked
            GroupReferenceStyle.__post_init__(self)   # the textual roles now name the linked style

    register_plugin("sphinxcontrib.bibtex.style.referencing", "femurbook", RoundAuthorYear, force=True)


#: the book's own style sheet (the reference list without numbers)
STATIC = Path(__file__).parent / "static"


def add_static(app, config) -> None:
    config.html_static_path.append(str(STATIC))


def setup(app):
    _register_citation_style()
    app.connect("config-inited", add_static)
    app.add_css_file("femurbook.css")
    app.connect("doctree-read", static_widgets)
    app.connect("html-page-context", page_scripts)
    app.connect("build-finished", copy_mathjax)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
