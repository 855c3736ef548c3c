"""tools/compare_executions.py: success intervals and paired step differences of two solves."""

from __future__ import annotations

import json
from pathlib import Path
from types import ModuleType

import pytest

from tests.tool_scripts import load_tool


def _tool() -> ModuleType:
    return load_tool("compare_executions")


def _result(steps: list[int | None], plan: list[str]) -> dict:
    executions = [{"success": s is not None, "steps": s or 500} for s in steps]
    return {"executions": executions, "options_in_plan": plan}


def test_pairs_compare_episode_by_episode_and_plans_are_checked(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    tool = _tool()
    low, high = tool.wilson(18, 20)
    assert low == pytest.approx(0.699, abs=1e-3) and high == pytest.approx(0.972, abs=1e-3)
    a = tmp_path / "a.json"
    b = tmp_path / "b.json"
    a.write_text(json.dumps(_result([100, 110, None, 120], ["x", "y"])))
    b.write_text(json.dumps(_result([104, 112, 130, None], ["x", "z"])))
    assert tool.main([str(a), str(b), "--original", str(a), str(a)]) == 0
    out = capsys.readouterr().out
    assert f"{b}: not the policy of {a}" in out and f"{a}: not the policy" not in out
    # Episodes 0 and 1 completed by both: differences 4 and 2.
    assert "paired step difference +3.0 +- 1.0 (2)" in out
    assert "3/4" in out
    b.write_text(json.dumps({"executions": [], "options_in_plan": [], "status": "timeout"}))
    assert tool.main([str(a), str(b)]) == 0
    assert "no executions (timeout)" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        tool.main([str(a)])
