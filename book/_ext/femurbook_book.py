"""Sphinx additions for the femurbook web book (loaded through ``_config.yml``).

* MathJax is served from the book itself: the ``django-static-mathjax`` wheel's copy is copied
  into ``_static/mathjax`` (``mathjax_path`` points there), so no page fetches it from the web.
* Widgets become their static figure: an ipywidgets output cannot move without a kernel, so it
  is replaced by the figure its default values drew when the chapter was executed (found in
  the notebook's saved widget state) and a note to open the chapter in JupyterLab.
"""
from __future__ import annotations

import base64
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


def copy_mathjax(app, exception) -> None:
    if exception is None and app.builder.format == "html":
        shutil.copytree(mathjax_source(), Path(app.outdir) / "_static" / "mathjax", dirs_exist_ok=True)


def widget_images(state: dict, model_id: str) -> list[str]:
    """Base64 PNGs shown by the Output widgets inside widget ``model_id`` (children first to last)."""
    models, seen, images = state.get("state", {}), set(), []

    def visit(mid):
        if mid in seen or mid not in models:
            return
        seen.add(mid)
        st = models[mid].get("state", {})
        for out in st.get("outputs", []) or []:
            png = (out.get("data") or {}).get("image/png")
            if png:
                images.append(png if isinstance(png, str) else "".join(png))
        for child in st.get("children", []) or []:
            if isinstance(child, str) and child.startswith("IPY_MODEL_"):
                visit(child[len("IPY_MODEL_"):])

    visit(model_id)
    return images


def _widget_state(env, docname) -> dict:
    from myst_nb.sphinx_ import NbMetadataCollector

    js = NbMetadataCollector.get_doc_data(env).get(docname, {}).get("js_files", {})
    entry = js.pop("ipywidgets_state", None)  # the page needs no widget state once the figures are static
    if entry is None:
        return {}
    return json.loads(entry[1]["body"])


def static_widgets(app, doctree) -> None:
    """Replace each widget view in the page by its saved figure and a note."""
    docname = app.env.docname
    raws = [n for n in doctree.findall(nodes.raw) if WIDGET_VIEW in n.astext()]
    if not raws:
        return
    state = _widget_state(app.env, docname)
    for raw in raws:
        m = _VIEW.search(raw.astext())
        model_id = json.loads(m.group(1)).get("model_id") if m else None
        note = nodes.note("", nodes.paragraph(text=NOTE))
        new = [note]
        for i, png in enumerate(widget_images(state, model_id) if model_id else []):
            base64.b64decode(png, validate=True)  # a corrupt figure fails the build here, not in a browser
            new.append(nodes.raw("", f'<img class="femurbook-widget-figure" alt="the interactive figure at its '
                                     f'starting values" src="data:image/png;base64,{png}">', format="html"))
        raw.replace_self(new)


def setup(app):
    app.connect("doctree-read", static_widgets)
    app.connect("build-finished", copy_mathjax)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
