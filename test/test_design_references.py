"""Every reference to the design resolves inside the repository (issue 14): the code, tests and docs cite
``docs/design.md §N`` (§N.M), and that section exists; nothing cites a document a clone does not hold (the
SPEC and STYLE files the project began from live outside it); every relative link of the Markdown files
points at a file that is there."""

from __future__ import annotations

import re
import subprocess

from conftest import REPO

DESIGN = REPO / "docs" / "design.md"
CITATION = re.compile(r"docs/design\.md §(\d+(?:\.\d+)?)")
OUTSIDE = re.compile(r"\b(?:SPEC|STYLE) §\d")
LINK = re.compile(r"\]\(([^)#\s]+)(?:#[^)]*)?\)")


def tracked_text_files() -> list:
    names = subprocess.run(["git", "ls-files"], cwd=REPO, capture_output=True, text=True, check=True).stdout.split()
    return [REPO / n for n in names if n.endswith((".py", ".md", ".yaml", ".txt", ".cfg", ".ini", ".toml"))
            or n in ("Makefile",) or n.startswith(("src/auv_", ".ci/")) and "/lib/" in n]


def design_sections() -> set[str]:
    return {m[1] for m in re.finditer(r"^#{2,3} (\d+(?:\.\d+)?)\.? ", DESIGN.read_text(), re.M)}


def test_every_design_citation_names_a_section_of_docs_design_md():
    sections = design_sections()
    assert {str(n) for n in range(1, 15)} <= sections, sorted(sections)
    missing = [f"{path.relative_to(REPO)}: §{number}" for path in tracked_text_files()
               for number in CITATION.findall(path.read_text(errors="replace")) if number not in sections]
    assert not missing, missing


def test_nothing_cites_a_document_outside_the_repository():
    found = [f"{path.relative_to(REPO)}:{line_number}: {line.strip()}" for path in tracked_text_files()
             if path.name != "test_design_references.py"
             for line_number, line in enumerate(path.read_text(errors="replace").splitlines(), 1)
             if OUTSIDE.search(line)]
    assert not found, "\n".join(found[:20])


def test_every_relative_link_of_the_markdown_files_points_at_a_file_of_the_repository():
    broken = []
    for path in tracked_text_files():
        if path.suffix != ".md":
            continue
        for target in LINK.findall(path.read_text()):
            if "://" in target or target.startswith("mailto:"):
                continue
            if not (path.parent / target).exists():
                broken.append(f"{path.relative_to(REPO)} -> {target}")
    assert not broken, broken
