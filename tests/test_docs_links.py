"""The documentation points where readers can follow it.

- No tracked file cites the background notes or the paper's text copy that the project was started
  from (they are not part of the repository; their knowledge lives in docs/).
- Every relative Markdown link in README.md, docs/*.md, scenarios/README.md and fmu_src/*/readme.md
  points to a file of the repository, and a ``#fragment`` to a heading of the target.
- Every "docs/<page>.md" a tracked file mentions exists, and "docs/<page>.md section N" names a
  section that the page has.
"""
from __future__ import annotations

import re
import subprocess
from functools import lru_cache
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# Spelled in two parts so that this file does not itself cite what it forbids.
FORBIDDEN = ("shared" + "/notes", "shared" + "/seed")

SKIP_DIRS = {".git", ".venv", ".ci-cache", "__pycache__", ".pytest_cache", "build", "dist"}


@lru_cache(maxsize=None)
def tracked_files() -> tuple[Path, ...]:
    """The repository's files: git's index, or (no git, e.g. an unpacked sdist) the tree without
    virtual environments, caches and build outputs."""
    try:
        out = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True,
                             timeout=60).stdout.decode()
        files = [ROOT / p for p in out.split("\0") if p]
        if files:
            return tuple(f for f in files if f.is_file())
    except (OSError, subprocess.SubprocessError):
        pass
    return tuple(p for p in sorted(ROOT.rglob("*")) if p.is_file()
                 and not SKIP_DIRS.intersection(p.relative_to(ROOT).parts)
                 and not any(part.endswith(".egg-info") for part in p.relative_to(ROOT).parts))


def _text(path: Path) -> str | None:
    data = path.read_bytes()
    if b"\0" in data:
        return None  # binary
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        return None


def _rel(path: Path) -> str:
    return path.relative_to(ROOT).as_posix()


def test_no_tracked_file_cites_the_background_notes():
    problems = []
    for path in tracked_files():
        text = _text(path)
        if text is None:
            continue
        for n, line in enumerate(text.splitlines(), 1):
            for bad in FORBIDDEN:
                if bad in line:
                    problems.append(f"{_rel(path)}:{n}: cites {bad}/..., which is not part of the "
                                    f"repository: point to the page in docs/ that holds it")
    assert not problems, "\n" + "\n".join(problems)


# --- Markdown ---------------------------------------------------------------------------------

FENCE = re.compile(r"^\s*(```|~~~)")
HEADING = re.compile(r"^#{1,6}\s+(.*?)\s*#*\s*$")
CODE_SPAN = re.compile(r"(`+)(.+?)\1")
INLINE_LINK = re.compile(r"!?\[(?:[^\[\]]|\[[^\[\]]*\])*\]\(\s*<?([^)\s>]*)>?(?:\s+[\"'(][^)]*)?\)")
REFERENCE_DEF = re.compile(r"^\s{0,3}\[[^\]]+\]:\s*<?(\S+?)>?(?:\s|$)")
SCHEME = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]*:")


def _prose_lines(text: str):
    """(line number, line) outside fenced code blocks, with inline code spans blanked."""
    fenced = False
    for n, line in enumerate(text.splitlines(), 1):
        if FENCE.match(line):
            fenced = not fenced
            continue
        if not fenced:
            yield n, CODE_SPAN.sub(lambda m: " " * len(m.group(0)), line)


def github_slug(heading: str) -> str:
    """The anchor GitHub gives a heading: lower case, punctuation dropped, spaces to hyphens."""
    heading = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", heading)  # a link's text only
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


@lru_cache(maxsize=None)
def headings(path: Path) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """(heading texts, anchors) of a Markdown file, anchors numbered as GitHub does for repeats."""
    texts, anchors, seen = [], [], {}
    fenced = False
    for line in path.read_text(encoding="utf-8").splitlines():
        if FENCE.match(line):
            fenced = not fenced
            continue
        m = None if fenced else HEADING.match(line)
        if m:
            texts.append(m.group(1))
            slug = github_slug(m.group(1))
            k = seen.get(slug, 0)
            seen[slug] = k + 1
            anchors.append(slug if k == 0 else f"{slug}-{k}")
    return tuple(texts), tuple(anchors)


def documentation_files() -> list[Path]:
    wanted = [ROOT / "README.md", ROOT / "scenarios" / "README.md"]
    wanted += sorted((ROOT / "docs").glob("*.md")) + sorted((ROOT / "fmu_src").glob("*/readme.md"))
    return [p for p in wanted if p.is_file()]


def _link_problem(md: Path, target: str, tracked: set[Path]) -> str | None:
    if not target or SCHEME.match(target) or target.startswith("//"):
        return None
    path_part, _, fragment = target.partition("#")
    dest = md if not path_part else (md.parent / path_part).resolve()
    if path_part:
        if not dest.exists():
            return f"links to {path_part}, which does not exist ({_rel_or_abs(dest)})"
        if tracked and dest.is_file() and dest not in tracked:
            return f"links to {path_part}, which exists here but is not tracked by git"
        if tracked and dest.is_dir() and not any(dest in f.parents for f in tracked):
            return f"links to the folder {path_part}, which holds no tracked file"
    if fragment and dest.is_file() and dest.suffix.lower() == ".md":
        if fragment not in headings(dest)[1]:
            return (f"links to #{fragment}, which is no heading of {_rel_or_abs(dest)} (its anchors: "
                    f"{', '.join(headings(dest)[1])})")
    return None


def _rel_or_abs(path: Path) -> str:
    try:
        return _rel(path)
    except ValueError:
        return str(path)


def test_relative_markdown_links_point_to_existing_files():
    files = documentation_files()
    assert ROOT / "README.md" in files and any(p.parent.name == "docs" for p in files)
    tracked = {p.resolve() for p in tracked_files()}
    problems, n_links = [], 0
    for md in files:
        for n, line in _prose_lines(md.read_text(encoding="utf-8")):
            targets = [m.group(1) for m in INLINE_LINK.finditer(line)]
            m = REFERENCE_DEF.match(line)
            if m:
                targets.append(m.group(1))
            for target in targets:
                n_links += 1
                why = _link_problem(md, target, tracked)
                if why:
                    problems.append(f"{_rel(md)}:{n}: {why}")
    assert not problems, "\n" + "\n".join(problems)
    assert n_links > 10  # the parser sees the links (a pattern that matches nothing would pass)


PAGE_CITATION = re.compile(r"(?<![\w/.-])docs/([\w-]+\.md)")
SECTION_CITATION = re.compile(r"docs/([\w-]+\.md)`?,?\s+sections?\s+(\d+(?:\.\d+)*)")


def test_cited_docs_pages_and_sections_exist():
    problems, n_cited = [], 0
    for path in tracked_files():
        if path.suffix not in (".py", ".md", ".txt", ".toml"):
            continue
        text = _text(path)
        if text is None:
            continue
        for m in PAGE_CITATION.finditer(text):
            if not (ROOT / "docs" / m.group(1)).is_file():
                line = text.count("\n", 0, m.start()) + 1
                problems.append(f"{_rel(path)}:{line}: cites docs/{m.group(1)}, which does not exist")
        for m in SECTION_CITATION.finditer(text):
            n_cited += 1
            page, number = ROOT / "docs" / m.group(1), m.group(2)
            line = text.count("\n", 0, m.start()) + 1
            if not page.is_file():
                problems.append(f"{_rel(path)}:{line}: cites docs/{m.group(1)}, which does not exist")
                continue
            numbered = re.compile(rf"{re.escape(number)}(\.|\s)")
            if not any(numbered.match(h) for h in headings(page)[0]):
                problems.append(f"{_rel(path)}:{line}: cites section {number} of docs/{m.group(1)}, "
                                f"which has no heading numbered {number}")
    assert not problems, "\n" + "\n".join(problems)
    assert n_cited > 5


def test_the_link_checker_finds_broken_links(tmp_path):
    # The checker itself, on a page with one good and three broken links (a test that cannot fail
    # would let broken links through).
    (tmp_path / "other.md").write_text("# Other page\n\n## 2. A section\n")
    md = tmp_path / "page.md"
    md.write_text("# Page\n")
    assert _link_problem(md, "other.md", set()) is None
    assert _link_problem(md, "other.md#2-a-section", set()) is None
    assert _link_problem(md, "#page", set()) is None
    assert _link_problem(md, "https://example.org/x.md", set()) is None
    assert "does not exist" in _link_problem(md, "missing.md", set())
    assert "no heading" in _link_problem(md, "other.md#3-b", set())
    assert "no heading" in _link_problem(md, "#nowhere", set())
    assert github_slug("5. The paper's four experiments, recomputed") == \
        "5-the-papers-four-experiments-recomputed"
    assert github_slug("6. Frequency response of Eq. (18) by averaging") == \
        "6-frequency-response-of-eq-18-by-averaging"
    lines = list(_prose_lines("see `[x](nowhere.md)`\n```\n[y](nowhere.md)\n```\n[z](here.md)\n"))
    assert [m.group(1) for _, line in lines for m in INLINE_LINK.finditer(line)] == ["here.md"]


TEST_REFERENCE = re.compile(r"`(?:tests/)?(?:(test_\w+)\.py::)?(test_\w+)`")


def test_tests_named_in_the_docs_exist():
    """docs/ names the test that checks each figure; a renamed or removed test must not leave the
    page pointing at nothing."""
    defined: dict[str, set[str]] = {}
    for path in sorted((ROOT / "tests").glob("test_*.py")):
        for m in re.finditer(r"^def (test_\w+)", path.read_text(encoding="utf-8"), re.M):
            defined.setdefault(m.group(1), set()).add(path.stem)
    problems, n_named = [], 0
    for md in sorted((ROOT / "docs").glob("*.md")):
        for n, line in enumerate(md.read_text(encoding="utf-8").splitlines(), 1):
            for m in TEST_REFERENCE.finditer(line):
                module, name = m.groups()
                n_named += 1
                if name in defined and (module is None or module in defined[name]):
                    continue
                if module is None and (ROOT / "tests" / f"{name}.py").is_file():
                    continue  # a test module named on its own
                where = f"tests/{module}.py" if module else "tests/"
                problems.append(f"{_rel(md)}:{n}: names {m.group(0)}, which is not a test in {where}")
    assert not problems, "\n" + "\n".join(problems)
    assert n_named > 20
