"""The README's Python examples run as written."""

import pathlib
import re

README = pathlib.Path(__file__).resolve().parents[1] / "README.md"
# A block preceded by "<!-- readme-test: not run (...) -->" reads files that a command of the README writes first (the
# comment says which, and names the test that runs the same calls).


def test_readme_python_blocks_run():
    blocks = re.findall(r"(<!-- readme-test: not run[^\n]*-->\n)?```python\n(.*?)```", README.read_text(), flags=re.S)
    assert blocks, "the README has no python example"
    skipped = [block for marker, block in blocks if marker]
    assert len(skipped) <= 1, "only the first screen's example may be left to the test it names"
    namespace: dict = {}
    try:
        for marker, block in blocks:
            if not marker:
                exec(compile(block, str(README), "exec"), namespace)
    finally:
        from torchrl_fusion.modules import FUSION_OPERATORS

        FUSION_OPERATORS.pop("task_weighted_geometric", None)
