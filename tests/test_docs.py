"""The repository stands alone: no tracked file points outside it, and every relative link of
the README and the manuals (docs/*.md) reaches a file of the repository (and a heading, when
the link names one)."""
from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
# spelled apart so that this file does not match itself
OUTSIDE = ("../" "shared", "MATH" ".md", "DESIGN" ".md")
MANUALS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
LINK = re.compile(r"(?<!\\)\[((?:[^\[\]\n]|\[[^\]\n]*\])*)\]\(\s*<?([^()\s<>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
FENCE = re.compile(r"^(```|~~~).*?^\1[^\n]*$", re.MULTILINE | re.DOTALL)
INDENTED = re.compile(r"(?:^(?: {4}|\t).*\n?)+", re.MULTILINE)


def tracked_files() -> list:
    """The files of the repository: git's list in a checkout, else the tree without build/."""
    try:
        out = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True,
                             check=True).stdout.decode()
        files = [ROOT / p for p in out.split("\0") if p]
    except (OSError, subprocess.CalledProcessError):
        skip = {".git", "build", "__pycache__", ".pytest_cache", ".hypothesis"}
        files = [p for p in ROOT.rglob("*")
                 if p.is_file() and not skip & set(p.relative_to(ROOT).parts)]
    return [p for p in files if p.is_file()]  # a deletion not yet committed is not a file


def test_no_tracked_file_points_outside_the_repository():
    found = []
    for path in tracked_files():
        try:
            text = path.read_text(encoding="utf-8")
        except (UnicodeDecodeError, OSError):
            continue  # binary
        for n, line in enumerate(text.splitlines(), 1):
            for needle in OUTSIDE:
                if needle in line:
                    found.append(f"{path.relative_to(ROOT)}:{n}: {needle}")
    assert not found, "\n".join(found)


def _prose(text: str) -> str:
    """Markdown without its code blocks (fenced or indented), where brackets are not links."""
    return INDENTED.sub("", FENCE.sub("", text))


def _anchors(path: Path) -> set:
    """GitHub's heading anchors: lower case, punctuation dropped, spaces to hyphens."""
    out = set()
    for line in _prose(path.read_text(encoding="utf-8")).splitlines():
        heading = re.match(r"^#{1,6}\s+(.*?)\s*#*\s*$", line)
        if heading:
            words = re.sub(r"[`*_]", "", heading.group(1)).strip().lower()
            out.add(re.sub(r"[^\w\- ]", "", words).replace(" ", "-"))
    return out


def relative_links(path: Path) -> list:
    links = []
    for _, target in LINK.findall(_prose(path.read_text(encoding="utf-8"))):
        if re.match(r"^[a-zA-Z][a-zA-Z0-9+.-]*:", target) or target.startswith("//"):
            continue  # https:, mailto: ... are not files of the repository
        links.append(target)
    return links


def test_the_manuals_have_links_to_check():
    assert "docs/model.md" in relative_links(ROOT / "README.md")
    assert len(relative_links(ROOT / "docs" / "model.md")) >= 5


@pytest.mark.parametrize("manual", MANUALS, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_every_relative_link_resolves_to_a_file_of_the_repository(manual):
    files = {p.resolve() for p in tracked_files()}
    folders = {parent for p in files for parent in p.parents}
    broken = []
    for target in relative_links(manual):
        file_part, _, anchor = target.partition("#")
        resolved = (manual.parent / file_part).resolve() if file_part else manual.resolve()
        if not resolved.is_relative_to(ROOT):
            broken.append(f"{target}: outside the repository")
        elif resolved not in files and resolved not in folders:
            broken.append(f"{target}: no such file in the repository")
        elif anchor and resolved.suffix == ".md" and anchor not in _anchors(resolved):
            broken.append(f"{target}: no heading #{anchor} in {resolved.name}")
    assert not broken, f"{manual.relative_to(ROOT)}:\n" + "\n".join(broken)
