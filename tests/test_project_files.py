"""The project's own files tell the truth: versions in step, the README's commands and options in
the CLI, every relative link of the README and docs/ to a file that exists, the citation and the
data licence consistent with what they describe."""
import fnmatch
import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

import femurbook

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
DOCS = sorted((ROOT / "docs").glob("*.md"))
#: docs pages written on other branches; a link to them is checked only once they exist
PAGES_ELSEWHERE = ("docs/what-happens-when.md", "docs/study-files.md")

CODE = re.compile(r"```[^\n]*\n(.*?)```|`([^`\n]+)`", re.S)
LINK = re.compile(r"!?\[[^\]]*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
OPTION = re.compile(r"--[a-z][a-z0-9-]*")
SEPARATORS = {"&&", "||", ";", "|"}


def _pyproject():
    return tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))


def _changelog_versions():
    text = (ROOT / "CHANGELOG.md").read_text(encoding="utf-8")
    return re.findall(r"^## \[(\d+\.\d+\.\d+)\] - \d{4}-\d{2}-\d{2}\s*$", text, flags=re.M)


def test_versions_in_step():
    versions = _changelog_versions()
    assert versions, "CHANGELOG.md has no '## [X.Y.Z] - YYYY-MM-DD' release heading"
    assert femurbook.__version__ == _pyproject()["project"]["version"] == versions[0]


def test_changelog_newest_first_one_heading_per_release():
    versions = _changelog_versions()
    keys = [tuple(int(p) for p in v.split(".")) for v in versions]
    assert keys == sorted(keys, reverse=True) and len(set(keys)) == len(keys)


def _help(*args) -> str:
    done = subprocess.run([sys.executable, "-m", "femurbook", *args, "--help"], capture_output=True, text=True,
                          cwd=ROOT, timeout=120)
    assert done.returncode == 0, done.stderr
    return done.stdout


def _options(sub: str) -> set:
    """The options of ``femurbook SUB --help``, and of its own sub-commands where it has them."""
    text = _help(sub)
    found = set(OPTION.findall(text))
    nested = re.search(r"^usage:[^{]*?(?:\s|\])\{([a-z,-]+)\} \.\.\.", text, flags=re.M)
    for name in (nested.group(1).split(",") if nested else []):
        found |= set(OPTION.findall(_help(sub, name)))
    return found


def _readme_cli():
    """(sub-commands, {(sub-command or None, option)}) that the README's code names.

    An option belongs to the ``femurbook`` sub-command before it in the same command; a code span
    that holds only options (```--quick```) belongs to the last sub-command named before it. Options
    of other commands (pip, pytest) are not the CLI's and are left out.
    """
    text = README.read_text(encoding="utf-8")
    subs, options, current = set(), set(), None
    for m in CODE.finditer(text):
        block = m.group(1) is not None
        for line in (m.group(1) or m.group(2)).splitlines():
            tokens = line.split("#")[0].split() if block else line.split()
            if not tokens:
                continue
            if not tokens[0].startswith("-"):
                current = "other"
            expect_sub = False
            for i, tok in enumerate(tokens):
                if expect_sub:
                    expect_sub = False
                    if re.fullmatch(r"[a-z][a-z-]*", tok):
                        subs.add(tok)
                        current = tok
                        continue
                if tok == "femurbook":
                    expect_sub, current = True, None
                elif tok in SEPARATORS:
                    current = "other"
                elif tok.startswith("--") and current != "other":
                    options.add((current, OPTION.match(tok).group(0)))
    return subs, options


def test_readme_commands_and_options_exist_in_the_cli():
    subs, options = _readme_cli()
    assert subs and options, "the README names no femurbook sub-command or option: the parser missed them"
    listed = re.search(r"\{([a-z,-]+)\}", _help()).group(1).split(",")
    assert not subs - set(listed), f"sub-commands the README names that the CLI lacks: {subs - set(listed)}"
    helps = {sub: _options(sub) for sub in listed}
    missing = sorted((sub, opt) for sub, opt in options
                     if opt not in (helps[sub] if sub in helps else set().union(*helps.values())))
    assert not missing, f"options the README names that the CLI's --help lacks: {missing}"


def _relative_links(page: Path):
    text = re.sub(r"```.*?```", "", page.read_text(encoding="utf-8"), flags=re.S)
    for target in LINK.findall(text):
        if re.match(r"[a-z][a-z0-9+.-]*:", target) or target.startswith("#"):
            continue  # a web address, mailto:, or an anchor in the page itself
        path = target.split("#")[0].split("?")[0]
        yield target, (page.parent / path).resolve()


def test_relative_links_point_at_files():
    pages = [README, *DOCS]
    assert len(pages) > 1, "docs/ holds no page"
    elsewhere = {(ROOT / p).resolve() for p in PAGES_ELSEWHERE}
    checked, broken = 0, []
    for page in pages:
        for target, path in _relative_links(page):
            checked += 1
            if not path.exists() and path not in elsewhere:
                broken.append(f"{page.relative_to(ROOT)}: {target}")
    assert checked >= 10, "found almost no links: the link pattern is broken"
    assert not broken, "relative links to missing files: " + "; ".join(broken)


@pytest.mark.parametrize("page", PAGES_ELSEWHERE)
def test_pages_written_on_other_branches(page):
    linked = any(path == (ROOT / page).resolve() for p in [README, *DOCS] for _, path in _relative_links(p))
    assert linked, f"{page} is not linked from the README or docs/"
    if not (ROOT / page).exists():
        pytest.skip(f"{page} is written on another branch; the links to it wait for it")


def test_every_file_in_the_package_data_folder_is_shipped():
    patterns = _pyproject()["tool"]["setuptools"]["package-data"]["femurbook"]
    data = ROOT / "femurbook" / "data"
    files = [p.relative_to(data.parent).as_posix() for p in data.iterdir() if p.is_file()]
    assert "data/LICENSE-DATA" in files
    unshipped = [f for f in files if not any(fnmatch.fnmatch(f, pat) for pat in patterns)]
    assert not unshipped, f"files in femurbook/data that pyproject's package-data leaves out: {unshipped}"


def test_data_licence_names_every_shipped_model_and_the_mpl():
    statement = (ROOT / "femurbook" / "data" / "LICENSE-DATA").read_text(encoding="utf-8")
    assert "Mozilla Public" in statement and "http://mozilla.org/MPL/2.0/" in statement
    for npz in sorted((ROOT / "femurbook" / "data").glob("*.npz")):
        assert npz.name in statement, f"LICENSE-DATA does not name {npz.name}"
    from importlib.metadata import metadata
    assert "MPL-2.0" in metadata("musculoskeletal-models")["License"]  # the licence the statement claims


def _bib_entry(key):
    bib = (ROOT / "book" / "references.bib").read_text(encoding="utf-8")
    body = re.search(r"@\w+\{" + key + r",(.*?)\n\}", bib, flags=re.S).group(1)
    return {k.lower(): v.strip() for k, v in re.findall(r"(\w+)\s*=\s*\{(.*?)\},?\s*$", body, flags=re.M)}


def test_citation_matches_the_project_and_the_book_s_reference():
    cff = yaml.safe_load((ROOT / "CITATION.cff").read_text(encoding="utf-8"))
    assert cff["cff-version"] == "1.2.0" and cff["message"] and cff["title"] and cff["authors"]
    assert str(cff["version"]) == femurbook.__version__
    assert cff["license"] == _pyproject()["project"]["license"]
    paper = next(r for r in cff["references"] if "femur" in r["title"])
    bib = _bib_entry("phillips2012")
    assert paper["title"] == bib["title"]
    assert paper["journal"] == bib["journal"].replace("--", "–")
    assert (str(paper["volume"]), str(paper["issue"]), str(paper["year"])) == (bib["volume"], bib["number"], bib["year"])
    assert f"{paper['start']}--{paper['end']}" == bib["pages"]
    assert paper["authors"][0]["family-names"] == bib["author"].split(",")[0]


def test_licence_is_mit_as_pyproject_declares():
    assert _pyproject()["project"]["license"] == "MIT"
    text = (ROOT / "LICENSE").read_text(encoding="utf-8")
    assert text.startswith("MIT License") and "the femurbook developers" in text


def test_readme_counts_of_the_book_hold():
    text = README.read_text(encoding="utf-8")
    chapters = sorted((ROOT / "book").glob("[0-8][0-9]-*.md"))  # the chapters, not the appendices (90-99)
    exercises = sum(p.read_text(encoding="utf-8").count(":::{admonition} Exercise") for p in chapters)
    solutions = sum(p.read_text(encoding="utf-8").count(":::{dropdown} Solution") for p in chapters)
    words = ("Zero One Two Three Four Five Six Seven Eight Nine Ten Eleven Twelve Thirteen Fourteen Fifteen"
             .split())
    assert f"{words[len(chapters)]} chapters in `book/`" in text
    assert f"exercises ({exercises} in all)" in text and solutions == exercises


def test_readme_picture_is_the_run_s_figure_it_names():
    from femurbook.results.figures import FIGURES

    text = README.read_text(encoding="utf-8")
    named = re.search(r"the run writes it as `([^`]+\.png)`", text).group(1)
    assert named in [name for name, _, _ in FIGURES]
    assert (ROOT / "book" / "figures" / "converged-femur.png").stat().st_size > 0
