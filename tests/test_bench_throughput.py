"""tools/bench_throughput.py: the raw MuJoCo loop it compares with replays the environment's own
trajectory, and its report is written from the results file."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pytest

from sharp_mj import tasks
from tests.tool_scripts import load_tool


@pytest.mark.parametrize(("robot", "env"), [("husky", "s1"), ("fetch", "m1")])
def test_the_raw_loop_replays_the_environments_trajectory(robot: str, env: str) -> None:
    """Bit for bit, for a robot ticked by its controller and one whose servos are set once."""
    tool = load_tool("bench_throughput")
    e = tasks.load(robot, env, task_kwargs={"task_id": 0, "seed": 0})
    spec = e.action_spec()
    actions = np.random.default_rng(0).uniform(spec.minimum, spec.maximum, (40, spec.shape[0]))
    recording = tool._Recording(e)
    final = tool.random_rollout(e, actions)
    recording.close()
    _, replayed = recording.replay()
    np.testing.assert_array_equal(replayed, final)
    assert recording.physics_steps == 40 * e.physics.robot.n_sub_steps


def test_the_step_section_reports_a_ratio(tmp_path: Path) -> None:
    tool = load_tool("bench_throughput")
    row = tool.bench_step("point", "s1", 30, 1)
    assert row["physics_steps"] == 30 * 20 and 0.0 < row["ratio"] < 2.0
    machine = {"cpu": "test", "commit": "0" * 40, "numerics": {"mode": "portable"}}
    (tmp_path / "results.json").write_text(json.dumps({"step": {"machine": machine,
                                                                "rows": [row]}}))  # fmt: skip
    tool.report(argparse.Namespace(dir=tmp_path))
    text = (tmp_path / "README.md").read_text()
    assert "| point | s1 |" in text and f"{row['ratio']:.2f}" in text


def test_the_sac_floor_counts_the_products_of_one_update() -> None:
    """Observations of 3, one action, one hidden layer of 4, batch 2, counted by hand: the
    actor on 4 rows (48 + 32), six critic passes (6 x 40), weight gradients (40 + 80), input
    gradients (16 + 16 + 80)."""
    tool = load_tool("bench_throughput")
    products = tool.sac_products(3, 1, (4,), 2)
    assert sum(m * k * n for m, k, n in products) == 552
    assert (4, 3, 4) in products and products.count((2, 4, 4)) == 8
    assert all(tool.time_products(products, 1, library=lib) > 0.0 for lib in ("torch", "numpy"))
