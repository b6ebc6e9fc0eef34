"""The Python code blocks of the README and of the docs pages run as written."""

from __future__ import annotations

import pathlib
import re
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def _blocks(page: pathlib.Path) -> list[str]:
    return re.findall(r"```python\n(.*?)```", page.read_text(encoding="utf-8"), re.S)


def test_the_readme_has_examples() -> None:
    assert _blocks(ROOT / "README.md"), "the README has no python example"


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
def test_python_blocks_run(page: pathlib.Path) -> None:
    try:
        for block in _blocks(page):
            exec(compile(block, str(page), "exec"), {})
    finally:
        ray = sys.modules.get("ray")  # the cluster page starts a local Ray cluster
        if ray is not None and ray.is_initialized():
            ray.shutdown()


def test_readme_links_stay_in_the_repository() -> None:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    for target in re.findall(r"\]\(([^)#\s]+)", text):
        assert not target.startswith(("http://", "https://")), f"README links outside: {target}"
        assert (ROOT / target).exists(), f"README links to a missing file: {target}"


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
def test_no_placeholder_is_left(page: pathlib.Path) -> None:
    # A table still to be filled in from a measurement is marked by a line such as BENCH_TABLE.
    left = re.findall(r"^[A-Z][A-Z_]{7,}$", page.read_text(encoding="utf-8"), re.M)
    assert not left, f"{page.name}: placeholders {left}"
