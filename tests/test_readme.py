"""The README's promises: its Python example runs, its results table is generated from the
committed runs, and it stays a page."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")


def test_the_python_example_runs(tmp_path: Path) -> None:
    section = README.split("## In Python", 1)[1]
    code = re.search(r"```python\n(.*?)```", section, re.S)
    assert code is not None
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run(
        [sys.executable, "-c", code.group(1)], cwd=tmp_path, env=env, capture_output=True,
        text=True, timeout=600, check=False,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.split()[0] == "solved", done.stdout


def test_the_results_table_is_the_one_the_committed_runs_give() -> None:
    if not (ROOT / "docs" / "results" / "headline" / "results.jsonl").is_file():
        pytest.fail("docs/results/headline/results.jsonl is missing")
    sys.path.insert(0, str(ROOT / "tools"))
    try:
        import readme_results
    finally:
        sys.path.pop(0)
    assert readme_results.main(["--check"]) == 0, "run python tools/readme_results.py"


def test_the_readme_is_a_page() -> None:
    assert len(README.splitlines()) <= 150
