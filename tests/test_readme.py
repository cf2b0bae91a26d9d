"""The Python examples of the README and of the docs pages run as written."""

import pathlib
import re

import pytest

REPO = pathlib.Path(__file__).resolve().parents[1]
PAGES = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]
# A block preceded by "<!-- readme-test: not run (...) -->" reads files that a command of the page writes first (the
# comment says which, and names the test that runs the same calls).


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(REPO)))
def test_python_blocks_run(page):
    blocks = re.findall(r"(<!-- readme-test: not run[^\n]*-->\n)?```python\n(.*?)```", page.read_text(), flags=re.S)
    if page.name == "README.md":
        assert blocks, "the README has no python example"
    skipped = [block for marker, block in blocks if marker]
    assert len(skipped) <= 1, "only one example per page may be left to the test it names"
    namespace: dict = {}
    try:
        for marker, block in blocks:
            if not marker:
                exec(compile(block, str(page), "exec"), namespace)
    finally:
        from torchrl_fusion.modules import FUSION_OPERATORS

        FUSION_OPERATORS.pop("task_weighted_geometric", None)


@pytest.mark.parametrize("page", [*PAGES, REPO / "REPRODUCTION.md"], ids=lambda p: str(p.relative_to(REPO)))
def test_relative_links_resolve(page):
    """Every relative link of a page names a file that exists (pages moved between folders keep their links)."""
    broken = [
        target
        for target in re.findall(r"\]\(([^)\s]+)\)", page.read_text())
        if not target.startswith(("http://", "https://", "mailto:", "#"))
        and not (page.parent / target.split("#")[0]).exists()
    ]
    assert not broken, f"{page.name} links to files that do not exist: {broken}"
