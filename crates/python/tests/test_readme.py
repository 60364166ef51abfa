"""The README's Python examples run as written (from a folder with the repository's configs)."""

import os
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]


def python_blocks():
    text = (ROOT / "README.md").read_text()
    return re.findall(r"```python\n(.*?)```", text, flags=re.S)


def test_the_readme_has_python_examples():
    assert len(python_blocks()) >= 2


@pytest.mark.parametrize("index", range(len(python_blocks())))
def test_a_readme_example_runs(tmp_path, monkeypatch, capsys, index):
    pytest.importorskip("gymnasium")
    (tmp_path / "configs").symlink_to(ROOT / "configs")
    monkeypatch.chdir(tmp_path)
    exec(compile(python_blocks()[index], f"README.md python block {index}", "exec"), {})
    # Every example prints something, the first ones a Pearson correlation.
    assert capsys.readouterr().out.strip()
