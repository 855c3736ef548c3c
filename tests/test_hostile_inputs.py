"""Hostile input at every entry point: one line on stderr naming the file or the argument and the
problem, exit code 2, nothing lost (a damaged file is kept aside, never replaced)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from sharp_mj import tasks
from sharp_mj.bench.harness import read_results
from sharp_mj.cli.main import main
from sharp_mj.core.exceptions import (
    ArgumentError,
    InvalidActionError,
    MapError,
    SharpError,
    TaskError,
)
from sharp_mj.core.maps import load_map
from sharp_mj.core.seeding import EpisodeSeeds, derive_seed
from sharp_mj.planning.solver import SolveSettings
from sharp_mj.tasks.gym import make_gym_env


def _cli(capsys: pytest.CaptureFixture[str], *argv: str) -> str:
    """Run ``sharp argv`` in this process: exit code 2 and one line on stderr, returned."""
    assert main(list(argv)) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("sharp "), err
    return err[0]


def _map(folder: Path, header: bytes, data: bytes = b"", **meta: object) -> Path:
    (folder / "m.pgm").write_bytes(header + data)
    fields = {"image": "m.pgm", "resolution": 0.1, "origin": [0.0, 0.0, 0.0], **meta}
    (folder / "m.yaml").write_text("".join(f"{k}: {v}\n" for k, v in fields.items()))
    return folder / "m.yaml"


def test_a_map_whose_header_claims_a_huge_image_is_refused_before_decoding(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bomb = _map(tmp_path, b"P5\n200000 200000\n255\n", b"\x00" * 10)
    with pytest.raises(MapError, match=r"m\.pgm: the map image is 40,000,000,000 pixels"):
        load_map(bomb)
    big = _map(tmp_path, b"P5\n6000 6000\n255\n", b"\x00" * 10)
    line = _cli(capsys, "abstraction", "--env", str(big), "--out", str(tmp_path / "a.png"))
    assert "m.pgm: the map image is 6000 x 6000 pixels, more than the 25,000,000" in line


@pytest.mark.parametrize(
    ("image", "meta", "problem"),
    [
        (b"P5\n100 80\n255\n" + b"\x00" * 100, {}, "cannot read the map image"),  # truncated
        (b"hello", {}, "cannot read the map image"),  # not an image
        (b"P5\n10 10\n255\n" + b"\xff" * 100, {"resolution": ".nan"}, "finite number"),
        (b"P5\n10 10\n255\n" + b"\xff" * 100, {"origin": "[.inf, 0, 0]"}, "finite numbers"),
        (b"P5\n10 10\n255\n" + b"\xff" * 100, {"resolution": -1}, "must be positive"),
    ],
)
def test_a_damaged_map_names_its_file(
    tmp_path: Path, image: bytes, meta: dict[str, object], problem: str
) -> None:
    with pytest.raises(MapError, match=problem):
        load_map(_map(tmp_path, image, **meta))


def test_map_paths_of_the_wrong_kind(tmp_path: Path) -> None:
    (tmp_path / "d.yaml").mkdir()
    with pytest.raises(MapError, match="d.yaml: is a folder"):
        load_map(tmp_path / "d.yaml")
    (tmp_path / "e.yaml").write_text("")
    with pytest.raises(MapError, match="expected a YAML mapping"):
        load_map(tmp_path / "e.yaml")
    (tmp_path / "b.yaml").write_bytes(b"\xff\xfe\x00binary")
    with pytest.raises(MapError, match="not a text file"):
        load_map(tmp_path / "b.yaml")
    with pytest.raises(MapError, match="the path of a YAML file"):
        load_map(5)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("flag", "value", "problem"),
    [
        ("--budget", "nan", "budget_s must be a finite number > 0"),
        ("--budget", "-3", "budget_s must be a finite number > 0"),
        ("--radius", "inf", "radius must be a finite number > 0"),
        ("--executions", "-1", "executions must be an int >= 0"),
        ("--failure-cost", "nan", "failure_cost must be a finite number >= 0"),
        ("--noise", "nan", "noise must be a finite number"),
        ("--seed", "-1", "seed must be a non-negative int"),
        ("--min-success", "2", "--min-success must lie in [0, 1]"),
    ],
)
def test_solve_refuses_numbers_out_of_range_before_it_starts(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, flag: str, value: str, problem: str
) -> None:
    line = _cli(
        capsys, "solve", "--robot", "point", "--env", "s1", "--task", "0", "--no-record",
        "--library", str(tmp_path / "lib"), flag, value,
    )  # fmt: skip
    assert problem in line


def test_solve_refuses_output_paths_of_the_wrong_kind_before_it_starts(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    (tmp_path / "file").write_text("x")
    (tmp_path / "folder").mkdir()
    base = ["solve", "--robot", "point", "--env", "s1", "--task", "0"]
    line = _cli(capsys, *base, "--no-record", "--library", str(tmp_path / "file"))
    assert "file: a file, where a folder belongs (option library)" in line
    line = _cli(capsys, *base, "--no-record", "--json", str(tmp_path / "folder"))
    assert "folder: a folder, where a file belongs (result)" in line
    line = _cli(
        capsys, *base, "--library", str(tmp_path / "lib"), "--record-dir", str(tmp_path / "file")
    )
    assert "a file, where a folder belongs (recordings)" in line
    assert (tmp_path / "file").read_text() == "x"  # nothing overwritten


def test_weights_that_are_not_weights(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    (tmp_path / "w.pt").write_bytes(b"P5\n1 1\n255\n\x00")
    line = _cli(
        capsys, "abstraction", "--env", "s1", "--no-cache", "--weights", str(tmp_path / "w.pt"),
        "--out", str(tmp_path / "a.png"),
    )  # fmt: skip
    assert "w.pt: cannot read the weights" in line


def test_bench_results_of_the_wrong_kind(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    (tmp_path / "rand.jsonl").write_bytes(b"\xa3\xff" * 500 + b"\n")
    assert "rand.jsonl: line 1 is not UTF-8 text" in _cli(
        capsys, "bench", "report", str(tmp_path / "rand.jsonl"), "-o", str(tmp_path / "r")
    )
    (tmp_path / "dir.jsonl").mkdir()
    assert "dir.jsonl: a folder, where the results file belongs" in _cli(
        capsys, "bench", "report", str(tmp_path / "dir.jsonl"), "-o", str(tmp_path / "r")
    )
    trials = _cli(
        capsys, "bench", "--methods", "rrt-replan", "--robots", "point", "--envs", "s1",
        "--trials", "-1", "--out", str(tmp_path / "b"),
    )  # fmt: skip
    assert "trials must be an int >= 1" in trials


def test_a_results_file_cut_by_a_killed_writer_resumes_and_keeps_the_cut_line(
    tmp_path: Path,
) -> None:
    path = tmp_path / "results.jsonl"
    path.write_text('{"key": "a"}\n{"key": "b", "sta')
    assert [run["key"] for run in read_results(path, repair=True)] == ["a"]
    assert path.read_text() == '{"key": "a"}\n'
    assert (tmp_path / "results.jsonl.damaged").read_text() == '{"key": "b", "sta\n'


@pytest.mark.parametrize(
    "call",
    [
        lambda: EpisodeSeeds(-1),
        lambda: EpisodeSeeds("7"),  # type: ignore[arg-type]
        lambda: derive_seed(1.5, "x"),  # type: ignore[arg-type]
        lambda: SolveSettings(budget_s=float("inf")),
        lambda: SolveSettings(workers=0),
        lambda: SolveSettings(options="voronoi"),
    ],
)
def test_argument_checks_raise_the_projects_own_error(call) -> None:
    with pytest.raises(SharpError) as info:
        call()
    assert isinstance(info.value, ValueError)  # and still what a caller of numpy expects


def test_a_string_library_folder_is_a_path() -> None:
    assert SolveSettings(library_dir="runs/x").library_dir == Path("runs/x")  # type: ignore[arg-type]


def test_tasks_and_gym_environments_refuse_malformed_actions_and_poses() -> None:
    with pytest.raises(TaskError, match="flat sequence"):
        tasks.load("husky", "s1", task_kwargs={"start": [[1.0, 2.0, 0.0]], "goal": (2, 2, 0)})
    with pytest.raises(TaskError, match="goal_tolerance must be a finite number"):
        tasks.load("husky", "s1", task_kwargs={"task_id": 0, "goal_tolerance": float("nan")})
    env = tasks.load("husky", "s1", task_kwargs={"task_id": 0})
    env.reset()
    for action, problem in (("go", "must hold numbers"), ([np.inf, 0, 0], "NaN or inf"),
                            ([0.1, 0.0], "shape")):  # fmt: skip
        with pytest.raises(InvalidActionError, match=problem):
            env.step(action)
    gym_env = make_gym_env("husky", "s1", task_kwargs={"task_id": 0})
    gym_env.reset(seed=0)
    with pytest.raises(InvalidActionError):
        gym_env.step(np.full(3, np.nan, dtype=np.float32))
    with pytest.raises(ArgumentError):
        gym_env.reset(seed=-5)


def test_a_damaged_hard_option_set_is_named_and_kept(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    from tests.tool_scripts import load_tool

    bench = load_tool("bench_hard_options")
    (tmp_path / "options.json").write_text('{"options": ')
    with pytest.raises(SystemExit) as exit_:
        bench.main(["run", "--methods", "fast", "--dir", str(tmp_path)])
    assert exit_.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert f"{tmp_path / 'options.json'}: not an options file of collect" in err
    assert (tmp_path / "options.json").read_text() == '{"options": '


def test_a_hard_option_set_names_the_commit_of_each_collection(tmp_path: Path) -> None:
    from tests.tool_scripts import load_tool

    bench = load_tool("bench_hard_options")
    options = tmp_path / "options.json"
    entries = [
        {"setting": "limo/s1", "option": "c0-1", "follower": 0.5},
        {"setting": "husky/s1@1.0", "option": "c1-0", "follower": 0.8, "commit": "abc1234"},
    ]
    options.write_text(json.dumps({"hard": [0.3, 0.9], "episodes": 20, "commit": "def5678",
                                   "options": entries}))  # fmt: skip
    line = bench.picked_from(options)
    assert "2 options" in line and "husky/s1@1.0 at abc1234; limo/s1 at def5678" in line
    options.write_text('{"options": [{"setting": 3}]}')
    assert "not in it" in bench.picked_from(options)


def test_follower_from_arrivals_names_an_option_the_map_lacks(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    from tests.tool_scripts import TOOLS, load_tool

    monkeypatch.syspath_prepend(str(TOOLS))  # as when it runs as a script: its folder first
    tool = load_tool("follower_from_arrivals")
    with pytest.raises(SystemExit) as exit_:
        tool.main(["--setting", "limo/s1", "--option", "c99-0", "--after", "c0-1"])
    assert exit_.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert "c99-0: no such centroid option in limo/s1" in err


def test_follower_tables_that_are_not_tables_are_named(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from tests.tool_scripts import load_tool

    tool = load_tool("follower_success")
    notes = tmp_path / "notes.md"
    notes.write_text("| a | b |\n")
    assert tool.main(["--compare", str(notes), str(tmp_path / "missing.md")]) == 2
    assert f"{notes}: no option rows of follower_success.py" in capsys.readouterr().err
    assert notes.read_text() == "| a | b |\n"


def test_handover_arrivals_names_a_library_that_is_not_there(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from tests.tool_scripts import load_tool

    tool = load_tool("handover_arrivals")
    missing = tmp_path / "lib"
    assert (
        tool.main(["--robot", "limo", "--env", "l1", "--task", "2", "--library", str(missing)]) == 2
    )
    assert f"{missing}: no such library folder" in capsys.readouterr().err
    assert not missing.exists()


def test_execution_takeovers_names_a_library_that_is_not_there(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from tests.tool_scripts import load_tool

    tool = load_tool("execution_takeovers")
    missing = tmp_path / "lib"
    argv = ["--robot", "limo", "--env", "l1", "--task", "0", "--library", str(missing)]
    assert tool.main(argv) == 2
    assert f"{missing}: no such library folder" in capsys.readouterr().err
    assert not missing.exists()
