"""The book's prose: every chapter short enough to read in a sitting, in short sentences.

The counter (femurbook.pipeline.prose) is checked on a small MyST text counted by hand, then
held to the limits on every chapter of the book.
"""
import pytest

from femurbook.pipeline import book, prose

#: A chapter's prose at most (words, without code, math and the dropdowns' solutions).
MAX_WORDS = 3600
#: The median sentence at most (words).
MAX_MEDIAN_SENTENCE = 22

SAMPLE = '''---
jupytext:
  formats: md:myst
---

(ch42)=
# 42. A test chapter

A bar carries a force. Heller et al. (2005) give $F_x$ in %BW, e.g. for walking!
Is it `run_femur` or {ref}`ch05`?

$$
E = \\sigma / \\varepsilon
$$

```{code-cell} ipython3
print("not prose. Not at all.")
```

* One list item without a stop
* Two items. Each ends here.

| a | b |
| --- | --- |
| three words here | x |

:::{admonition} Check yourself
:class: tip
1. Why?
:::

:::{dropdown} Answers
Never counted, at all.
:::

<!-- a comment. Not counted. -->
'''


def test_counter_on_a_text_counted_by_hand():
    got = prose.count(SAMPLE)
    # the heading: "42." "A" "test" "chapter" (4 words, no sentence);
    # the paragraph: "A bar carries a force." (5) | "Heller et al. (2005) give in %BW, e.g. for walking!"
    #   (10: the math is dropped, "al. (" and "e.g. for" end no sentence) | "Is it W or W?" (5: inline
    #   code and a role are one word each, the lone "?" none);
    # the list: "One list item without a stop" (6) | "Two items." (2) | "Each ends here." (3);
    # the table: "a b" and "three words here x" (6 words, no sentence); the admonition's "Why?" (1);
    # the front matter, label, math, code cell, directive lines, option, dropdown, comment: nothing
    assert got.words == 4 + 20 + 6 + 5 + 6 + 1
    assert got.sentences == (5, 10, 5, 6, 2, 3, 1)
    assert got.median_sentence == 5.0


def test_counter_drops_a_nested_dropdown_and_keeps_what_follows():
    text = "::::{dropdown} Solution 1.1\n:::{note}\nHidden words here.\n:::\n::::\n\nShown words.\n"
    got = prose.count(text)
    assert (got.words, got.sentences) == (2, (2,))


@pytest.mark.parametrize("path", book.chapters(), ids=lambda p: p.name)
def test_every_chapter_is_short_in_short_sentences(path):
    got = prose.count_file(path)
    assert got.words <= MAX_WORDS, f"{path.name}: {got.words:,} words of prose, at most {MAX_WORDS:,}"
    assert got.median_sentence <= MAX_MEDIAN_SENTENCE, (
        f"{path.name}: median sentence {got.median_sentence:.1f} words, at most {MAX_MEDIAN_SENTENCE}")


def test_reading_table_reads_each_chapter_at_the_stated_speeds(tmp_path):
    """Two chapters written here: 240 prose words and 20 code lines, then 600 words and no code;
    at 120-200 words and 10-20 code lines a minute they take 2.2-4.0 and 3.0-5.0 minutes."""
    from femurbook.pipeline import prose

    words = " ".join(["bone"] * 11 + ["grows."])               # a sentence of 12 words
    code = "\n".join(f"x{i} = {i}" for i in range(20))
    (tmp_path / "01-one.md").write_text(f"# 1. One\n\n{' '.join([words] * 20)}\n\n```{{code-cell}} ipython3\n"
                                        f":tags: [remove-input]\n\n{code}\n```\n", encoding="utf-8")
    (tmp_path / "02-two.md").write_text(f"# 2. Two\n\n{' '.join([words] * 50)}\n", encoding="utf-8")
    # the heading counts as prose too: "1. One" is two words, "2. Two" two
    table = prose.reading_table({"01": ("seconds", "three bars")}, book=tmp_path).splitlines()
    assert table[2] == "| 1. One | 2–4 | seconds | three bars |"           # 242/200 + 20/20 = 2.2; 242/120 + 2 = 4.0
    assert table[3] == "| 2. Two | 3–5 | see its introduction |  |"       # 602/200 = 3.0; 602/120 = 5.0
    assert prose.code_lines(f"```{{code-cell}} ipython3\n---\ntags: [x]\n---\n{code}\n\n```\n") == 20
