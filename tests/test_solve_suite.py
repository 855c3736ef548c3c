"""A suite folder resumes only with the settings its tasks ran with, and says so otherwise."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.tool_scripts import load_tool


@pytest.fixture()
def suite():  # noqa: ANN201
    return load_tool("solve_suite")


def _finished(out: Path, folder: str, tasks: tuple[int, ...]) -> Path:
    """A suite folder whose tasks are already done, so that ``main`` runs no solve."""
    path = out / folder
    path.mkdir(parents=True)
    for task in tasks:
        (path / f"task{task}.json").write_text(
            json.dumps({"status": "solved", "success_rate": 1.0})
        )
        (path / f"task{task}.wall").write_text("1.0")
    return path


def test_first_use_records_the_settings(suite, tmp_path: Path) -> None:
    folder = _finished(tmp_path, "point-s1-centroid", (0,))
    argv = ["--robot", "point", "--tasks", "0", "--out", str(tmp_path), "--noise", "1.0"]
    assert suite.main(argv) == 0
    held = json.loads((folder / "suite.json").read_text())
    assert held["robot"] == "point" and held["solve_arguments"] == ["--noise", "1.0"]
    assert suite.main(argv) == 0  # the same settings resume
    assert "| 0 | solved | 100% |" in (folder / "table.md").read_text()


def test_other_settings_are_refused(suite, tmp_path: Path, capsys) -> None:
    folder = _finished(tmp_path, "point-s1-centroid", (0,))
    base = ["--robot", "point", "--tasks", "0", "--out", str(tmp_path)]
    assert suite.main(base) == 0
    capsys.readouterr()
    assert suite.main([*base, "--noise", "1.0", "--budget", "60"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert str(folder / "suite.json") in err
    assert "budget None there, 60.0 asked" in err and "'--noise', '1.0'" in err
    assert json.loads((folder / "suite.json").read_text())["budget"] is None  # kept as it was


def test_a_damaged_result_is_named(suite, tmp_path: Path, capsys) -> None:
    folder = _finished(tmp_path, "point-s1-centroid", (0, 1))
    (folder / "task1.json").write_text('{"status": "sol')
    assert suite.main(["--robot", "point", "--tasks", "0", "1", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(folder / "task1.json") in err
    assert (folder / "task1.json").read_text() == '{"status": "sol'  # nothing replaced
