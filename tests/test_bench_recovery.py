"""tools/bench_recovery.py: committed tables come from their results, failures say where."""

from __future__ import annotations

import shutil
from pathlib import Path
from types import ModuleType

import pytest

from sharp_mj.planning.result import SolveResult
from tests.tool_scripts import load_tool

ROOT = Path(__file__).parents[1]


def _tool() -> ModuleType:
    return load_tool("bench_recovery")


@pytest.mark.parametrize(
    "folder",
    [
        "recovery",
        "long_plans",
        "start_room/long_plans",
        "turn_brake/long_plans",
        "turn_brake/long_plans_centre",
        "turn_brake/l3_task4_profiles",
        "turn_brake/long_plans_ln",
        "turn_brake/long_plans_ln_derived",
        "turn_brake/long_plans_ln_derived_suites",
        "handover_chain/long_plans",
    ],
)
def test_the_committed_table_is_generated_from_the_committed_results(
    folder: str, tmp_path: Path
) -> None:
    committed = ROOT / "docs" / "results" / folder
    shutil.copy(committed / "results.jsonl", tmp_path / "results.jsonl")
    assert _tool().main(["report", "--dir", str(tmp_path)]) == 0
    assert (tmp_path / "README.md").read_text() == (committed / "README.md").read_text()


def test_failed_executions_name_their_status_and_last_option() -> None:
    def run(status: str, *options: str) -> dict[str, object]:
        success = status == "reached_goal"
        return {"status": status, "option_sequence": options, "success": success}

    result = SolveResult(status="solved")
    result.executions = [
        run("reached_goal", "a", "b"),
        run("collision", "a", "b"),
        run("collision", "a", "b"),
        run("timeout", "a"),
    ]
    part = _tool()._executions(result)
    assert part["failed_in"] == {"collision in b": 2, "timeout in a": 1}
    assert _tool()._failed_in(part) == "collision in b x2, timeout in a x1"
    assert _tool()._failed_in({"success_rate": 1.0}) == "-"  # lines from before it was kept


def test_a_folder_without_results_is_one_line_and_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert _tool().main(["report", "--dir", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and str(tmp_path / "results.jsonl") in err


def test_each_setting_has_its_own_key_so_a_rerun_resumes_only_its_own_tasks() -> None:
    def key(*extra: str) -> str:
        argv = ["run", "--robot", "husky", "--env", "l2", *extra]
        parser_args = _tool()._parser().parse_args(argv)
        return str(_tool()._key(parser_args, 3))

    assert key() == "husky/l2/3/noise=None"
    assert key("--options", "interface") == "husky/l2/3/noise=None/options=interface"
    assert key("--plan-success", "0.9", "--profile", "fast-ln-burn-in") == (
        "husky/l2/3/noise=None/plan_success=0.9/profile=fast-ln-burn-in"
    )
