"""The benchmark harness: the grid, the resumable JSONL file, the report, and the Ray backend."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import matplotlib.image
import pytest

from sharp_mj.bench.harness import (
    BenchError,
    append_result,
    bench_profile,
    grid,
    noise_delta,
    read_results,
    run_bench,
)
from sharp_mj.bench.report import markdown_table, summary_rows, write_report
from sharp_mj.cli.main import main
from sharp_mj.core.exceptions import UnknownNameError

QUICK = bench_profile("quick")


def _rrt_cells(tasks: list[int]) -> list:
    """RRT-replan runs of the point robot on S1 (a few seconds each), with a budget generous
    enough that the outcome does not depend on the machine's load."""
    cells = grid(methods=["rrt-replan"], robots=["point"], envs=["s1"], profile=QUICK, tasks=tasks)
    return [replace(c, budget_s=600.0) for c in cells]


def test_grid_orders_chains_by_task_and_validates_names() -> None:
    cells = grid(
        methods=["sharp", "rrt-replan"],
        robots=["husky"],
        envs=["s1", "l1"],
        profile=bench_profile("standard"),
        noises=["0x", "default"],
    )
    assert len(cells) == 2 * 2 * 2 * 5
    chain = [c.task for c in cells if c.chain == ("sharp", "husky", "l1", "0x", 0)]
    assert chain == [0, 1, 2, 3, 4]
    assert {c.budget_s for c in cells if c.env == "s1"} == {300.0}
    assert {c.budget_s for c in cells if c.env == "l1"} == {1200.0}
    assert len({c.key for c in cells}) == len(cells)
    with pytest.raises(UnknownNameError, match="rrt-replan"):
        grid(methods=["ppo"], robots=["husky"], envs=["s1"], profile=QUICK)
    with pytest.raises(UnknownNameError, match="standard"):
        bench_profile("huge")
    with pytest.raises(BenchError, match="2x"):
        grid(methods=["sac"], robots=["husky"], envs=["s1"], profile=QUICK, noises=["loud"])


def test_noise_levels_name_multiples_of_the_default() -> None:
    from sharp_mj.robots_xml import get_robot

    default = get_robot("husky").default_noise
    assert noise_delta("husky", "default") == default
    assert noise_delta("husky", "2x") == pytest.approx(2 * default)
    assert noise_delta("husky", "0x") == 0.0 and noise_delta("husky", "0.25") == 0.25
    with pytest.raises(BenchError, match=">= 0"):
        noise_delta("husky", "-1")


def test_results_file_resumes_and_skips_finished_runs(tmp_path: Path) -> None:
    results = tmp_path / "results.jsonl"
    first = run_bench(_rrt_cells([0]), results, out_dir=tmp_path, record=False)
    assert first.finished == 1 and first.skipped == 0
    # A killed writer leaves half a line: it is dropped and the file repaired.
    with results.open("ab") as f:
        f.write(b'{"key": "rrt-replan/point/s1/noise=default/trial=0/task=1", "sta')
    second = run_bench(_rrt_cells([0, 1]), results, out_dir=tmp_path, record=False)
    assert second.skipped == 1 and second.finished == 1
    runs = read_results(results)
    assert [r["task"] for r in runs] == [0, 1]
    assert all(r["status"] == "solved" and r["method"] == "rrt-replan" for r in runs)
    assert all(len(r["execution_steps"]) == QUICK.executions for r in runs)
    third = run_bench(_rrt_cells([0, 1]), results, out_dir=tmp_path, record=False)
    assert third.finished == 0 and third.skipped == 2 and len(read_results(results)) == 2


def test_a_damaged_results_line_is_reported_with_file_and_line(tmp_path: Path) -> None:
    results = tmp_path / "r.jsonl"
    append_result(results, {"key": "a"})
    with results.open("a") as f:
        f.write("not json\n")
    with pytest.raises(BenchError, match=r"r.jsonl: line 2 is not JSON"):
        read_results(results)


def _hand_written_runs() -> list[dict]:
    def run(method: str, task: int, status: str, t: float, rate: float, steps: float) -> dict:
        return {
            "key": f"{method}/husky/s1/noise=default/trial=0/task={task}",
            "method": method,
            "robot": "husky",
            "env": "s1",
            "noise": "default",
            "trial": 0,
            "task": task,
            "budget_s": 300.0,
            "status": status,
            "time_to_policy_s": t,
            "success_rate": rate,
            "mean_steps": steps,
            "wall_s": t + 5,
            "options_learned": ["a", "b"] if method == "sharp" and task == 0 else [],
            "options_reused": ["a"] if method == "sharp" and task == 1 else [],
        }

    nan = float("nan")
    return [
        run("sharp", 0, "solved", 100.0, 0.9, 300.0),
        run("sharp", 1, "solved", 10.0, 1.0, 200.0),
        run("sac", 0, "timeout", nan, 0.0, nan),
        run("sac", 1, "solved", 250.0, 0.5, 600.0),
        run("rrt-replan", 0, "solved", 1.0, 0.4, 400.0),
        run("rrt-replan", 1, "solved", 3.0, 0.6, nan),
    ]


def test_report_builds_plots_and_table_from_a_results_file(tmp_path: Path) -> None:
    results = tmp_path / "results.jsonl"
    for run in _hand_written_runs():
        append_result(results, run)
    rows = {r["method"]: r for r in summary_rows(read_results(results))}
    assert rows["sharp"]["solved"] == 2 and rows["sharp"]["median_time_to_policy_s"] == 55.0
    assert rows["sharp"]["mean_success_rate"] == pytest.approx(0.95)
    assert rows["sharp"]["options_learned"] == 2 and rows["sharp"]["options_reused"] == 1
    assert rows["sac"]["solved"] == 1 and rows["sac"]["mean_steps"] == 600.0
    assert rows["rrt-replan"]["mean_steps"] == 400.0  # runs without successes leave no steps
    table = markdown_table(read_results(results))
    assert "| husky | s1 | default | sharp | 2/2 | 55.0 | 95% | 250 | 2 / 1 |" in table
    assert "| husky | s1 | default | sac | 1/2 | 250.0 | 50% | 600 |  |" in table

    assert main(["bench", "report", str(results), "-o", str(tmp_path / "report")]) == 0
    written = sorted(p.name for p in (tmp_path / "report").iterdir())
    assert written == [
        "option_reuse.png",
        "solved_vs_time_husky_s1_default.png",
        "steps_success.png",
        "table.md",
    ]
    image = matplotlib.image.imread(tmp_path / "report" / "steps_success.png")
    assert image.ndim == 3 and image.shape[0] > 100
    with pytest.raises(BenchError, match="lacks"):
        write_report([{"key": "x"}], tmp_path / "bad")


def test_bench_cli_reports_bad_input(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "--profile", "huge"]) == 2
    assert "quick" in capsys.readouterr().err
    assert main(["bench", "report", str(tmp_path / "missing.jsonl"), "-o", str(tmp_path)]) == 2


@pytest.mark.timeout(600)
def test_ray_backend_runs_a_two_cell_grid_on_a_local_ray(tmp_path: Path) -> None:
    ray = pytest.importorskip("ray")
    results = tmp_path / "results.jsonl"
    cells = _rrt_cells([0, 1])
    try:
        state = run_bench(
            cells,
            results,
            out_dir=tmp_path,
            workers=2,
            backend="ray",
            record=False,
        )
    finally:
        ray.shutdown()
    assert state.finished == 2
    runs = read_results(results)
    assert sorted(r["task"] for r in runs) == [0, 1]
    assert all(r["status"] == "solved" for r in runs)
    assert json.loads(results.read_text().splitlines()[0])["key"].startswith("rrt-replan/")
