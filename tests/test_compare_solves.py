"""tools/compare_solves.py: the committed profile comparison is what its JSON files say."""

from __future__ import annotations

import importlib.util
from pathlib import Path
from types import ModuleType

ROOT = Path(__file__).parents[1]
RESULTS = ROOT / "docs" / "results" / "solve_profiles"


def _tool() -> ModuleType:
    spec = importlib.util.spec_from_file_location(
        "compare_solves", ROOT / "tools" / "compare_solves.py"
    )
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_committed_tables_are_generated_from_the_committed_results() -> None:
    for name in ("limo-s1", "husky-s1-noise1"):
        folders = [RESULTS / f"{name}-{m}" for m in ("fast", "fast-nstep", "rrt-replan")]
        assert _tool().table(folders) == (RESULTS / f"{name}.md").read_text(), name


def test_a_missing_folder_is_one_line_and_exit_2(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    assert _tool().main([str(tmp_path / "nothing")]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
