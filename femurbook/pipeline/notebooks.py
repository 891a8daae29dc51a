"""``femurbook notebooks``: the chapters as Jupyter notebooks that render where students read them.

    femurbook notebooks notebooks/        # every chapter as notebooks/NN-name.ipynb
    femurbook notebooks --normalise       # the chapters in the form jupytext saves them

JupyterLab, Notebook 7, VS Code and Colab render CommonMark, HTML and MathJax, not MyST. The
notebook edition turns a chapter's MyST into what they render: an admonition becomes a block
quote under a bold title, a ``dropdown`` solution an HTML ``<details>`` block (folded) whose
code cells are collapsed, a ``{cite:t}`` or ``{cite:p}`` the author-year text of
``book/references.bib``, a ``{ref}`` a link to the section's notebook, and ``(label)=`` lines
go. A directive or role the edition cannot render stops it with an error naming the chapter.

The chapters themselves stay MyST Markdown (jupytext). ``normalise`` writes each chapter as
jupytext writes it when JupyterLab saves it (with ``book/jupytext.toml``, which keeps the version
of jupytext out of the header), so opening, running and saving a chapter changes no byte.
"""
from __future__ import annotations

import argparse
import copy
import re
import shutil
import sys
from pathlib import Path
from types import MappingProxyType
from urllib.parse import quote

from ..errors import FemurbookError
from ..io import atomic_write
from .book import BOOK, chapters

#: The kernel a chapter names: the one ``pip install ipykernel`` installs (``python3``), with its
#: display name, so that JupyterLab starting it leaves the chapter's header as it is.
KERNELSPEC = {"display_name": "Python 3 (ipykernel)", "language": "python", "name": "python3"}
#: The chapters' text format (jupytext's MyST Markdown).
MYST = {"extension": ".md", "format_name": "myst"}
#: Folders beside the chapters that their code reads (copied into the edition's folder).
RESOURCES = ("data", "figures", "studies")
#: MyST admonitions and the title each shows when it has no title of its own.
ADMONITIONS = MappingProxyType({**{name: name.capitalize() for name in (
    "note", "tip", "hint", "important", "warning", "caution", "attention", "danger", "error")}, "seealso": "See also"})
#: The tag of a solution's code cell (the web book folds it; the edition collapses it).
HIDE_CELL = "hide-cell"
#: Said inside a solution's ``<details>`` when its code is the collapsed cell after it.
SOLUTION_CODE = "*The code of this solution is the collapsed cell below: click its bar to open it.*"

_FENCE = re.compile(r"^(?P<fence>:{3,}|`{3,})\{(?P<name>[a-z][\w-]*)\}\s*(?P<arg>.*?)\s*$")
_CODE_FENCE = re.compile(r"^(`{3,}|~{3,})")
_OPTION = re.compile(r"^:[\w-]+:(\s.*)?$")
_LABEL = re.compile(r"^\(([\w.:-]+)\)=\s*$")
_ROLE = re.compile(r"\{(?P<role>[a-z][\w:-]*)\}`(?P<body>[^`]+)`")
_HEADING = re.compile(r"^#{1,6}\s+(.*?)\s*#*\s*$")
_EXPLICIT = re.compile(r"^(?P<text>.*?)\s*<(?P<target>[^<>]+)>$", re.S)


# ---------------------------------------------------------------------------------------------
# reading changes nothing: the chapters in the form jupytext saves them

def jupytext_config(book=BOOK):
    """The jupytext configuration JupyterLab's jupytext applies to the chapters of ``book``."""
    from jupytext.config import load_jupytext_config

    return load_jupytext_config(str(Path(book) / "00-chapter.md"))


def saved_text(text: str, book=BOOK, kernelspec=None) -> str:
    """``text`` (a chapter) as jupytext writes it when JupyterLab saves the chapter: read, the
    kernel's spec set (``kernelspec``, default the chapter's own), written back."""
    import jupytext

    config = jupytext_config(book)
    notebook = jupytext.reads(text, fmt=dict(MYST), config=config)
    if kernelspec is not None:
        notebook.metadata["kernelspec"] = dict(kernelspec)
    return jupytext.writes(notebook, fmt=dict(MYST), config=config)


def normalise(book=BOOK, log=print) -> list[Path]:
    """Rewrite every chapter of ``book`` in the form jupytext saves it, naming ``KERNELSPEC``;
    returns the chapters that changed (a chapter already in that form is not touched)."""
    if not Path(book).is_dir() or not chapters(book):
        raise FemurbookError(f"no chapters (files named NN-name.md) in {book}/: give the book's folder with --book")
    changed = []
    for path in chapters(book):
        text = path.read_text(encoding="utf-8")
        new = saved_text(text, book, kernelspec=KERNELSPEC)
        if new != text:
            atomic_write(path, new)
            changed.append(path)
            log(f"normalised {path}")
    return changed


# ---------------------------------------------------------------------------------------------
# citations and cross-references

def _bib_fields(body: str) -> dict[str, str]:
    """``name = {value}`` fields of one BibTeX entry (braces balanced, outer ones dropped)."""
    fields, i = {}, 0
    for m in re.finditer(r"(\w+)\s*=\s*\{", body):
        if m.start() < i:
            continue
        depth, j = 1, m.end()
        while depth and j < len(body):
            depth += {"{": 1, "}": -1}.get(body[j], 0)
            j += 1
        fields[m.group(1).lower()] = body[m.end():j - 1]
        i = j
    return fields


def _plain(tex: str) -> str:
    """BibTeX text as plain text: braces gone, ``--`` an en dash, ``\\emph{x}`` as *x*."""
    tex = re.sub(r"\\emph\{([^{}]*)\}", r"*\1*", tex)
    return tex.replace("---", "—").replace("--", "–").replace("{", "").replace("}", "").replace("~", " ")


def bibliography(bibfile) -> dict[str, dict]:
    """The entries of a BibTeX file: key → fields, with ``surnames`` (the authors' last names)."""
    text = Path(bibfile).read_text(encoding="utf-8")
    entries = {}
    for m in re.finditer(r"^@(\w+)\{([^,\s]+),(.*?)^\}", text, re.M | re.S):
        fields = _bib_fields(m.group(3))
        authors = [a.strip() for a in re.split(r"\s+and\s+", fields.get("author", "")) if a.strip()]
        fields["surnames"] = [_plain(a.split(",")[0] if "," in a else a.split()[-1]) for a in authors]
        fields["kind"] = m.group(1).lower()
        entries[m.group(2)] = fields
    return entries


def _authors(entry: dict) -> str:
    names = entry["surnames"]
    return names[0] if len(names) == 1 else " and ".join(names) if len(names) == 2 else f"{names[0]} et al."


def cite(role: str, keys: str, bib: dict, where: str) -> str:
    """A citation role as the web book prints it: ``cite:t`` Frost (2003), ``cite:p`` (Frost, 2003),
    ``cite:year`` 2003, linked to the edition's reference list."""
    parts = []
    for key in (k.strip() for k in keys.split(",")):
        if key not in bib:
            raise FemurbookError(f"{where}: {{{role}}}`{key}` is not in references.bib: add the entry or fix the key")
        entry = bib[key]
        year = _plain(entry.get("year", "n.d."))
        if role == "cite:t":
            parts.append(f"{_authors(entry)} ({year})")
        elif role == "cite:year":
            parts.append(year)
        else:
            parts.append(f"{_authors(entry)}, {year}")
    text = "; ".join(parts)
    if role in ("cite", "cite:p", "cite:ps"):
        text = f"({text})"
    return f"[{text}](references.ipynb)"


def heading_anchor(text: str) -> str:
    """The anchor JupyterLab gives a heading: its text with every space a dash."""
    plain = re.sub(r"[`*_]", "", text)
    return quote(plain.replace(" ", "-"), safe="-._~()!*'+,;=:@/?$&")


def labels(book=BOOK) -> dict[str, tuple[str, str, str]]:
    """Every ``(label)=`` of the chapters: label → (notebook file, anchor, the heading's text)."""
    found = {}
    for path in chapters(book):
        lines = path.read_text(encoding="utf-8").splitlines()
        for i, line in enumerate(lines):
            m = _LABEL.match(line)
            if not m:
                continue
            heading = next((h for h in (_HEADING.match(x) for x in lines[i + 1:i + 4] if x.strip()) if h), None)
            if heading is None:
                raise FemurbookError(f"{path.name}: the label ({m.group(1)})= is not followed by a heading")
            title = heading.group(1)
            first = not any(_LABEL.match(x) for x in lines[:i])
            found[m.group(1)] = (path.with_suffix(".ipynb").name, "" if first else heading_anchor(title), title)
    return found


def reference(role: str, body: str, refs: dict, notebook: str, where: str) -> str:
    """``{ref}``, ``{numref}`` or ``{eq}`` as a link to the labelled section's notebook."""
    m = _EXPLICIT.match(body)
    text, target = (m.group("text"), m.group("target")) if m else (None, body.strip())
    if target not in refs:
        raise FemurbookError(f"{where}: {{{role}}}`{body}` names no label of the chapters: "
                             f"add the ({target})= line or fix the reference")
    file, anchor, title = refs[target]
    text = (text or title).replace("%s", title)
    if role == "eq":
        text = f"({text})"
    href = ("" if file == notebook else file) + (f"#{anchor}" if anchor else "")
    return f"[{text}]({href or '#'})"


# ---------------------------------------------------------------------------------------------
# MyST Markdown as CommonMark

def _roles(line: str, context: dict) -> str:
    where = context["where"]

    def one(m):
        role, body = m.group("role"), m.group("body")
        if role.startswith("cite"):
            return cite(role, body, context["bib"], where)
        if role in ("ref", "numref", "eq", "doc"):
            return reference(role, body, context["refs"], context["notebook"], where)
        if role.startswith("glue"):
            return f"`{body}`"   # a value glued by a cell: its name (the notebook shows the cell's output)
        if role == "math":
            return f"${body}$"
        if role in ("sub", "sup", "kbd", "abbr"):
            return f"<{role}>{body}</{role}>"
        if role in ("code", "samp", "file", "term", "guilabel"):
            return f"`{body}`"
        raise FemurbookError(f"{where}: the role {{{role}}} has no notebook rendering: "
                             "add it to femurbook/pipeline/notebooks.py or write plain Markdown")

    # roles never reach into code spans: split them out first
    parts = re.split(r"(``[^`]+``|`[^`]+`)", line)
    out, i = [], 0
    while i < len(parts):
        part = parts[i]
        if i % 2 == 0 and i + 1 < len(parts) and re.search(r"\{[a-z][\w:-]*\}$", part):
            # the backticks of a role were split off as a code span: rejoin them
            joined = part + parts[i + 1]
            out.append(_ROLE.sub(one, joined))
            i += 2
            continue
        out.append(part if i % 2 else _ROLE.sub(one, part))
        i += 1
    return "".join(out)


def _quote(lines: list[str]) -> list[str]:
    return [f"> {x}" if x.strip() else ">" for x in lines]


def markdown(source: str, context: dict) -> tuple[str, bool]:
    """A Markdown cell's MyST source as CommonMark with HTML; also whether it ends in a solution."""
    lines, out, i, ends_in_solution = source.splitlines(), [], 0, False
    while i < len(lines):
        line = lines[i]
        code = _CODE_FENCE.match(line)
        fence = _FENCE.match(line)
        if code and not fence:
            end = next((j for j in range(i + 1, len(lines)) if lines[j].startswith(code.group(1))), len(lines) - 1)
            out += lines[i:end + 1]
            i = end + 1
            continue
        if _LABEL.match(line):
            i += 1
            if not out and i < len(lines) and not lines[i].strip():
                i += 1
            continue
        if not fence:
            out.append(_roles(line, context))
            i += 1
            continue
        mark, name, arg = fence.group("fence"), fence.group("name"), fence.group("arg")
        end = next((j for j in range(i + 1, len(lines)) if lines[j].strip() == mark), None)
        if end is None:
            raise FemurbookError(f"{context['where']}: the directive {{{name}}} is not closed by a {mark} line")
        body = lines[i + 1:end]
        while body and _OPTION.match(body[0]):
            body = body[1:]
        inner, _ = markdown("\n".join(body), context)
        inner_lines = inner.splitlines()
        title = _roles(arg, context)
        if name == "dropdown":
            summary = re.sub(r"\*([^*]+)\*", r"<em>\1</em>", title or "Solution")
            out += ["<details>", f"<summary>{summary}</summary>", ""] + inner_lines
            out += ["", "</details>"]
            ends_in_solution = all(not x.strip() for x in lines[end + 1:])
        elif name == "admonition" or name in ADMONITIONS:
            head = title or ADMONITIONS.get(name, "Note")
            out += _quote([f"**{head}**", ""] + inner_lines)
            ends_in_solution = False
        else:
            raise FemurbookError(f"{context['where']}: the directive {{{name}}} has no notebook rendering: "
                                 "add it to femurbook/pipeline/notebooks.py or write plain Markdown")
        i = end + 1
    while out and not out[0].strip():
        out.pop(0)
    return "\n".join(out).rstrip(), ends_in_solution


def _fold(cell) -> None:
    """Collapse a solution's code cell in JupyterLab, Notebook 7 and VS Code (source and output)."""
    cell.metadata.setdefault("jupyter", {}).update(source_hidden=True, outputs_hidden=True)
    cell.metadata["collapsed"] = True


def chapter_notebook(path, bib: dict, refs: dict):
    """One chapter as an nbformat notebook of the edition."""
    import jupytext
    import nbformat

    path = Path(path)
    nb = jupytext.read(path)
    context = {"bib": bib, "refs": refs, "notebook": path.with_suffix(".ipynb").name, "where": path.name}
    cells, after_solution = [], False
    for cell in nb.cells:
        cell = copy.deepcopy(cell)
        if cell.cell_type == "markdown":
            cell.source, after_solution = markdown(cell.source, context)
            if not cell.source.strip():
                continue
        elif cell.cell_type == "code":
            if HIDE_CELL in cell.metadata.get("tags", []):
                _fold(cell)
                if after_solution and cells and cells[-1].cell_type == "markdown":
                    last = cells[-1]
                    last.source = re.sub(r"\n*</details>$", f"\n\n{SOLUTION_CODE}\n\n</details>", last.source)
            after_solution = False
        cells.append(cell)
    out = nbformat.v4.new_notebook(cells=cells)
    out.metadata["kernelspec"] = dict(KERNELSPEC)
    out.metadata["language_info"] = {"name": "python"}
    out.metadata["femurbook"] = {"source": f"book/{path.name}"}
    for i, cell in enumerate(out.cells):
        cell["id"] = f"{path.stem[:2]}-{i:03d}"   # the same ids at every writing
    return out


def references_notebook(book, bib: dict):
    """The edition's reference list: book/references.md's opening and every entry of references.bib."""
    import nbformat

    def entry_text(key, e):
        names = ", ".join(_plain(a) for a in re.split(r"\s+and\s+", e.get("author", "")))
        where = _plain(e.get("journal") or e.get("booktitle") or e.get("publisher") or "")
        bits = [f"{names} ({_plain(e.get('year', 'n.d.'))}). {_plain(e.get('title', ''))}."]
        if where:
            vol = _plain(e.get("volume", ""))
            bits.append(f"*{where}*" + (f", {vol}" if vol else "") + (f", {_plain(e['pages'])}" if "pages" in e else "")
                        + ".")
        if "note" in e:
            bits.append(_plain(e["note"]) + ".")
        return " ".join(bits)

    items = sorted(bib.items(), key=lambda kv: (kv[1]["surnames"], kv[1].get("year", "")))
    intro = "# References"
    page = Path(book) / "references.md"
    if page.exists():
        text = page.read_text(encoding="utf-8").split("```{bibliography}")[0]
        context = {"bib": bib, "refs": {}, "notebook": "references.ipynb", "where": page.name}
        intro = markdown(text, context)[0].replace("](references.ipynb)", "](#References)")
    body = "\n".join(f"- {entry_text(k, e)}" for k, e in items)
    nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_markdown_cell(intro + "\n\n" + body)])
    nb.cells[0]["id"] = "references"
    nb.metadata["kernelspec"] = dict(KERNELSPEC)
    return nb


def _cells_hash(nb) -> str:
    """A hash of a notebook's cell types and sources (not outputs, not execution counts)."""
    import hashlib

    h = hashlib.sha256()
    for cell in nb.cells:
        h.update(f"{cell.cell_type}\0{cell.source}\0".encode("utf-8"))
    return h.hexdigest()


def _edited(path: Path) -> bool:
    """Whether a notebook of the edition was changed in Jupyter: its cells differ from those it was
    written with (outputs and execution counts are not a student's work; a file of no edition is)."""
    import nbformat

    try:
        nb = nbformat.read(path, as_version=4)
    except Exception:   # noqa: BLE001 - an unreadable file is kept, not overwritten
        return True
    return nb.metadata.get("femurbook", {}).get("cells_sha256") != _cells_hash(nb)


def edition(out, book=BOOK, force: bool = False, log=print) -> list[Path]:
    """Write every chapter of ``book`` as ``out/NN-name.ipynb``, the reference list as
    ``out/references.ipynb``, and copy the folders the chapters read (``RESOURCES``).
    Returns the notebooks written. A notebook of ``out`` whose cells were edited since it was
    written is kept (and named), unless ``force``."""
    import nbformat

    book, out = Path(book), Path(out)
    if not (book / "references.bib").is_file() or not chapters(book):   # (a missing folder has no .bib)
        raise FemurbookError(f"no chapters and references.bib in {book}/: give the book's folder with --book")
    if out.exists() and not out.is_dir():
        raise FemurbookError(f"{out} is a file, not a folder: give a folder for the notebook edition")
    if out.resolve() == book.resolve():
        raise FemurbookError(f"the edition cannot be written into the book's own folder {book}/: give another OUT")
    bib, refs = bibliography(book / "references.bib"), labels(book)
    notebooks = [(p.with_suffix(".ipynb").name, chapter_notebook(p, bib, refs)) for p in chapters(book)]
    notebooks.append(("references.ipynb", references_notebook(book, bib)))
    out.mkdir(parents=True, exist_ok=True)
    written, kept = [], []
    for name, nb in notebooks:
        nb.metadata.setdefault("femurbook", {})["cells_sha256"] = _cells_hash(nb)
        target = out / name
        if target.exists() and not force and _edited(target):
            kept.append(target)
            continue
        atomic_write(target, nbformat.writes(nb) + "\n")
        written.append(target)
    for folder in RESOURCES:
        if (book / folder).is_dir():
            shutil.copytree(book / folder, out / folder, dirs_exist_ok=True)
    for target in kept:
        log(f"kept {target}: you changed it (move it away, or give --force, to get the chapter's edition)")
    log(f"wrote {len(written)} notebooks into {out}/: open them with `jupyter lab {out}`")
    return written


# ---------------------------------------------------------------------------------------------
# the command line

def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("out", nargs="?", default="notebooks",
                   help="folder of the notebook edition (default notebooks/)")
    p.add_argument("--book", default=str(BOOK), help=f"the book's source folder (default {BOOK})")
    p.add_argument("--force", action="store_true", help="overwrite notebooks of OUT you changed")
    p.add_argument("--normalise", action="store_true",
                   help="rewrite the chapters in book/ in the form jupytext saves them (for authors), no edition")


def run(args) -> int:
    if args.normalise:
        changed = normalise(args.book)
        print(f"{len(changed)} chapters normalised" if changed else "every chapter is in jupytext's form")
        return 0
    edition(args.out, book=args.book, force=args.force)
    return 0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="femurbook notebooks", description=__doc__.split("\n")[0])
    add_arguments(p)
    args = p.parse_args(argv)
    try:
        return run(args)
    except FemurbookError as exc:
        print(f"femurbook: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
