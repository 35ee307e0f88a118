"""Every relative link and every repository path that README.md and docs/*.md name exists.

Scripts move and results folders get renamed; a README that points at a file that is not
there sends a newcomer nowhere. Checked: markdown links and images (with their ``#anchor``
against the target's headings), and every path under the package, script, test and
results folders mentioned in the text or in a command. A path given to ``--out`` or
``--merge`` is what a command writes, so it may be absent.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = sorted([ROOT / "README.md", *(ROOT / "docs").glob("*.md")])

FENCE = re.compile(r"^```.*?^```", re.S | re.M)
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")
HEADING = re.compile(r"^#{1,6}\s+(.+?)\s*#*\s*$", re.M)
FOLDERS = "examples|benchmarks|results|sa_envs|sa_agents|baselines|tests|docs"
# a path under one of FOLDERS, not an env ID such as sa_envs/UGV-Terrain-D1-v0
MENTION = re.compile(rf"(?<![\w/.-])(?:\.\./)?(?!sa_envs/[A-Z])((?:{FOLDERS})/[\w./*-]*)")
OUTPUT = re.compile(rf"--(?:out|merge)[ =]+(?:\.\./)?((?:{FOLDERS})/[\w./-]*)")


def slug(heading: str) -> str:
    """GitHub's anchor for a heading: lower case, punctuation dropped, spaces to hyphens."""
    text = re.sub(r"[`*_]|\[([^\]]*)\]\([^)]*\)", r"\1", heading).strip().lower()
    return re.sub(r"[^\w\- ]", "", text).replace(" ", "-")


def anchors(path: Path) -> set[str]:
    return {slug(h) for h in HEADING.findall(FENCE.sub("", path.read_text()))}


def outputs() -> set[str]:
    """The paths commands in the docs write that are not in the repository."""
    found: set[str] = set()
    for doc in DOCS:
        found |= {p.rstrip("/.") for p in OUTPUT.findall(doc.read_text())}
    return {path for path in found if not exists(path, ROOT)}


def exists(relative: str, base: Path) -> bool:
    if "*" in relative:
        return any(base.glob(relative))
    return (base / relative).exists()


def broken_links(doc: Path) -> list[str]:
    broken = []
    for target in LINK.findall(FENCE.sub("", doc.read_text())):
        if re.match(r"[a-z]+:", target):  # http:, https:, mailto:
            continue
        path, _, anchor = target.partition("#")
        file = (doc.parent / path).resolve() if path else doc
        if not file.exists():
            broken.append(f"{target}: no such file")
        elif anchor and file.suffix == ".md" and anchor not in anchors(file):
            broken.append(f"{target}: no heading #{anchor} in {file.name}")
    return broken


def missing_paths(doc: Path, written: set[str]) -> list[str]:
    missing = []
    for raw in MENTION.findall(doc.read_text()):
        path = raw.rstrip(".,:;")
        if not path or exists(path, ROOT):
            continue
        if any(path == out or path.startswith(out + "/") for out in written):
            continue
        missing.append(path)
    return sorted(set(missing))


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_resolves(doc):
    assert broken_links(doc) == []


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_named_path_exists(doc):
    assert missing_paths(doc, outputs()) == []


def test_the_checks_catch_a_broken_link_a_missing_path_and_a_missing_anchor(tmp_path):
    doc = tmp_path / "page.md"
    doc.write_text(
        "# Top\n\n## Set up (fresh venv)\n\n[ok](#set-up-fresh-venv) [self](page.md#top)\n"
        "[gone](nowhere.md) [bad anchor](page.md#nothing) [web](https://example.org)\n"
        "Run `python benchmarks/no_such_script.py --out results/made-by-it`;"
        " see results/made-by-it/table.md and tests/test_docs_links.py.\n"
    )
    assert slug("Compare methods: `sa-compare`") == "compare-methods-sa-compare"
    assert slug("The README's main job") == "the-readmes-main-job"
    assert broken_links(doc) == [
        "nowhere.md: no such file",
        "page.md#nothing: no heading #nothing in page.md",
    ]
    written = {p.rstrip("/.") for p in OUTPUT.findall(doc.read_text())}
    assert written == {"results/made-by-it"}
    assert missing_paths(doc, written) == ["benchmarks/no_such_script.py"]
