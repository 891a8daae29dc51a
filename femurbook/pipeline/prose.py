"""The prose of a book chapter: how many words it has and how long its sentences are.

    python -m femurbook.pipeline.prose book/*.md   # words, sentences and median sentence per chapter

A chapter is a MyST Markdown notebook. Its prose is what is left without the front matter,
the code cells and other fenced blocks, display and inline math, HTML comments, labels
(``(ch08)=``), the directive lines (``:::{admonition} ...``) with their options
(``:class: tip``), and the dropdowns (the exercises' solutions and the answers to the
"Check yourself" questions). An inline role or inline code counts as one word: ``{ref}`ch05```,
``{glue:text}`x:.2f```, ```run_femur```. Headings and table rows count as words but are not
sentences; every other paragraph and list item is cut into sentences after a ``.``, ``!`` or
``?`` that is followed by a space and a capital letter (so "et al. (2005)" and "e.g. a bar"
end no sentence), and at its own end.
"""
from __future__ import annotations

import re
import statistics
import sys
from dataclasses import dataclass
from pathlib import Path

_FRONT_MATTER = re.compile(r"\A---\n.*?\n---\n", re.S)
_FENCE = re.compile(r"^(`{3,}|~{3,}).*?^\1[ \t]*$", re.S | re.M)
_DISPLAY_MATH = re.compile(r"\$\$.*?\$\$", re.S)
_INLINE_MATH = re.compile(r"\$[^$\n]+\$")
_COMMENT = re.compile(r"<!--.*?-->", re.S)
_ROLE = re.compile(r"\{[\w:-]+\}`[^`]*`")
_CODE = re.compile(r"`[^`\n]+`")
_DIRECTIVE = re.compile(r"^(:{3,})\{([\w-]+)\}.*$")
_OPTION = re.compile(r"^:[\w-]+:.*$")
_LABEL = re.compile(r"^\([\w-]+\)=\s*$")
_LIST_ITEM = re.compile(r"^\s*(?:[*+-]|\d+[.)])\s+")
_SENTENCE_END = re.compile(r"(?<=[.!?])[)\"'”’*]*\s+(?=[*_\"“(]*[A-Z])")
_WORD = re.compile(r"\w", re.U)


@dataclass(frozen=True)
class Prose:
    """The prose of one chapter: its word count and the length (words) of each sentence."""

    words: int
    sentences: tuple[int, ...]

    @property
    def median_sentence(self) -> float:
        """The median sentence length in words (0 for a text without sentences)."""
        return float(statistics.median(self.sentences)) if self.sentences else 0.0


def prose_text(text: str) -> list[tuple[str, str]]:
    """The chapter's prose as blocks ``(kind, text)``; kind is "sentences", "heading" or "table"."""
    text = _FRONT_MATTER.sub("", text, count=1)
    text = _FENCE.sub("\n", text)
    text = _COMMENT.sub(" ", text)
    text = _DISPLAY_MATH.sub("\n", text)
    lines, skip_depth, just_opened = [], None, False
    for line in text.splitlines():
        stripped = line.strip()
        opened = _DIRECTIVE.match(stripped)
        if skip_depth is not None:           # inside a dropdown: drop everything up to its fence
            if stripped == skip_depth:
                skip_depth = None
            lines.append("")
            continue
        if opened:
            if opened.group(2) == "dropdown":
                skip_depth = opened.group(1)
            lines.append("")
            just_opened = True
            continue
        if re.fullmatch(r":{3,}", stripped) or _LABEL.match(stripped) or (just_opened and _OPTION.match(stripped)):
            lines.append("")
            continue
        just_opened = False
        lines.append(line)
    blocks, current = [], []

    def close():
        if current:
            blocks.append(("sentences", " ".join(current)))
            current.clear()

    for line in lines:
        stripped = line.strip()
        if not stripped:
            close()
        elif stripped.startswith("#"):
            close()
            blocks.append(("heading", stripped.lstrip("#")))
        elif stripped.startswith("|"):
            close()
            if not re.fullmatch(r"[|:\-\s]+", stripped):
                blocks.append(("table", stripped.replace("|", " ")))
        elif _LIST_ITEM.match(line):
            close()
            current.append(_LIST_ITEM.sub("", line))
        else:
            current.append(stripped)
    close()
    return blocks


def _words(text: str) -> int:
    text = _ROLE.sub(" W ", text)
    text = _CODE.sub(" W ", text)
    text = _INLINE_MATH.sub(" ", text)
    return sum(1 for token in text.split() if _WORD.search(token))


def count(text: str) -> Prose:
    """Count the prose words and the sentence lengths of a MyST chapter's source ``text``."""
    words, sentences = 0, []
    for kind, block in prose_text(text):
        words += _words(block)
        if kind != "sentences":
            continue
        for sentence in _SENTENCE_END.split(_CODE.sub(" W ", _ROLE.sub(" W ", block))):
            n = _words(sentence)
            if n:
                sentences.append(n)
    return Prose(words, tuple(sentences))


def count_file(path) -> Prose:
    """:func:`count` of the chapter file at ``path``."""
    return count(Path(path).read_text(encoding="utf-8"))


_CODE_CELL = re.compile(r"^```\{code-cell\}[^\n]*\n(.*?)^```[ \t]*$", re.S | re.M)
_TITLE = re.compile(r"^# (.+)$", re.M)
#: Reading speeds: words of prose and lines of code a minute, (slow, fast).
WORDS_PER_MINUTE = (120, 200)
CODE_LINES_PER_MINUTE = (10, 20)


def code_lines(text: str) -> int:
    """The lines of code a reader meets in a chapter: the non-blank lines of its code cells
    (without a cell's ``---`` options block or its ``:tags:`` line)."""
    n = 0
    for body in _CODE_CELL.findall(text):
        body = re.sub(r"\A---\n.*?\n---\n", "", body, flags=re.S)
        n += sum(1 for line in body.splitlines() if line.strip() and not _OPTION.match(line))
    return n


def reading_minutes(text: str) -> tuple[float, float]:
    """(shortest, longest) minutes to read a chapter: its prose words (:func:`count`) at
    :data:`WORDS_PER_MINUTE` plus its code lines at :data:`CODE_LINES_PER_MINUTE`."""
    words, lines = count(text).words, code_lines(text)
    return (words / WORDS_PER_MINUTE[1] + lines / CODE_LINES_PER_MINUTE[1],
            words / WORDS_PER_MINUTE[0] + lines / CODE_LINES_PER_MINUTE[0])


def reading_table(run_time: dict, book=None) -> str:
    """A Markdown table of the book's chapters: title, reading time (minutes) and run time.

    ``run_time`` {chapter number "04": (how long, why)}; ``book``: the chapters' folder
    (default: the book beside the package)."""
    from .book import BOOK, chapters

    rows = ["| chapter | read (min) | run | why it takes that long |", "| --- | --- | --- | --- |"]
    for path in chapters(BOOK if book is None else book):
        text = path.read_text(encoding="utf-8")
        low, high = reading_minutes(text)
        title = _TITLE.search(text)
        when, why = run_time.get(path.name[:2], ("see its introduction", ""))
        rows.append(f"| {title.group(1) if title else path.stem} | {low:.0f}–{high:.0f} | {when} | {why} |")
    return "\n".join(rows)


def main(argv=None) -> int:
    paths = sys.argv[1:] if argv is None else argv
    for path in paths:
        p = count_file(path)
        print(f"{Path(path).name:32s} {p.words:6,d} words {len(p.sentences):5d} sentences, "
              f"median {p.median_sentence:4.1f} words")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
