"""tools/compare_solves.py: the committed profile comparison is what its JSON files say."""

from __future__ import annotations

from pathlib import Path
from types import ModuleType

import pytest

from tests.tool_scripts import load_tool

ROOT = Path(__file__).parents[1]
RESULTS = ROOT / "docs" / "results" / "solve_profiles"


def _tool() -> ModuleType:
    return load_tool("compare_solves")


def test_the_committed_tables_are_generated_from_the_committed_results() -> None:
    compared = {
        "limo-s1": ("fast", "fast-nstep", "rrt-replan"),
        "husky-s1-noise1": ("fast", "fast-nstep", "rrt-replan"),
        **dict.fromkeys(("husky-s1", "husky-s2", "fetch-m1", "fetch-m2"), ("fast", "fast-nstep")),
    }
    for name, methods in compared.items():
        folders = [RESULTS / f"{name}-{m}" for m in methods]
        assert _tool().table(folders) == (RESULTS / f"{name}.md").read_text(), name


COMPARISONS = {
    "critic_burn_in/limo-s1-noise1": (
        "critic_burn_in/limo-s1-noise1-fast-nstep",
        "critic_burn_in/limo-s1-noise1-fast-ln-burn-in",
        "car_controller/limo-s1-noise1-rrt-replan",
    ),
    "plan_success/limo-s1-noise1": (
        "critic_burn_in/limo-s1-noise1-fast-nstep",
        "plan_success/limo-s1-noise1-fast-nstep-plan0.9",
        "critic_burn_in/limo-s1-noise1-fast-ln-burn-in",
        "plan_success/limo-s1-noise1-fast-ln-burn-in-plan0.9",
        "car_controller/limo-s1-noise1-rrt-replan",
    ),
    "plan_success/limo-s1": (
        "car_controller/limo-s1-sharp",
        "plan_success/limo-s1-fast-nstep-plan0.9",
        "car_controller/limo-s1-rrt-replan",
    ),
    "plan_success/limo-s2": (
        "car_controller/limo-s2-sharp",
        "plan_success/limo-s2-fast-nstep-plan0.9",
        "car_controller/limo-s2-rrt-replan",
    ),
    "plan_success/husky-s2-noise1": (
        "plan_success/husky-s2-noise1-fast-nstep-plan0.9",
        "plan_success/husky-s2-noise1-rrt-replan",
    ),
    **{
        f"plan_success/husky-{env}": (
            f"clearance/husky-{env}-sharp-after",
            f"plan_success/husky-{env}-fast-nstep-plan0.9",
        )
        for env in ("s1", "s2")
    },
    "limo_l1/limo-l1": (
        "limo_l1/limo-l1-fast-nstep",
        "limo_l1/limo-l1-fast-nstep-plan0.9",
        "limo_l1/limo-l1-rrt-replan",
    ),
    "start_room/husky-s1-noise1": (
        "clearance/husky-s1-noise1-sharp-after",
        "start_room/husky-s1-noise1-sharp",
    ),
    "option_sets/limo-s1-noise1": (
        "option_sets/limo-s1-noise1-centroid",
        "option_sets/limo-s1-noise1-interface",
        "car_controller/limo-s1-noise1-rrt-replan",
    ),
    "turn_brake/husky-s1": (
        "clearance/husky-s1-sharp-after",
        "turn_brake/husky-s1-sharp-brake",
        "turn_brake/husky-s1-rrt-replan-brake",
    ),
    "turn_brake/husky-s2": (
        "clearance/husky-s2-sharp-after",
        "turn_brake/husky-s2-sharp-brake",
        "turn_brake/husky-s2-rrt-replan-brake",
    ),
    "turn_brake/husky-s1-noise1": (
        "start_room/husky-s1-noise1-sharp",
        "turn_brake/husky-s1-noise1-sharp-brake",
        "clearance/husky-s1-noise1-rrt-replan-after",
        "turn_brake/husky-s1-noise1-rrt-replan-brake",
    ),
    "turn_brake/husky-s2-noise1": (
        "plan_success/husky-s2-noise1-rrt-replan",
        "turn_brake/husky-s2-noise1-sharp-brake",
        "turn_brake/husky-s2-noise1-rrt-replan-brake",
    ),
    **{
        f"turn_brake/husky-{m}-ln": (
            f"turn_brake/husky-{m}-sharp-brake",
            f"turn_brake/husky-{m}-ln-plan0.9",
            f"turn_brake/husky-{m}-rrt-replan-brake",
        )
        for m in ("s1", "s2", "s1-noise1", "s2-noise1")
    },
    **{
        f"{folder}/executions100/husky-{m}": (
            f"{folder}/executions100/husky-{m}-sharp-library",
            f"{folder}/executions100/husky-{m}-rrt-replan",
        )
        for folder in ("turn_brake", "handover_chain")
        for m in ("l1", "l3")
    },
    "plan_success/husky-s1-noise1": (
        "clearance/husky-s1-noise1-sharp-after",
        "plan_success/husky-s1-noise1-fast-nstep-plan0.9",
        "clearance/husky-s1-noise1-rrt-replan-after",
    ),
    "task_legs/husky-s2": (
        "turn_brake/husky-s2-sharp-brake",
        "task_legs/husky-s2-moved",
        "task_legs/husky-s2-plan0.9-moved",
        "task_legs/husky-s2-ends",
        "turn_brake/husky-s2-rrt-replan-brake",
    ),
    "task_legs/husky-s2-noise1": (
        "turn_brake/husky-s2-noise1-sharp-brake",
        "task_legs/husky-s2-noise1-moved",
        "task_legs/husky-s2-noise1-widened",
        "task_legs/husky-s2-noise1-ends",
        "turn_brake/husky-s2-noise1-rrt-replan-brake",
    ),
    "task_legs/husky-s1": (
        "turn_brake/husky-s1-sharp-brake",
        "task_legs/husky-s1-ends",
        "turn_brake/husky-s1-rrt-replan-brake",
    ),
    "task_legs/husky-s1-noise1": (
        "turn_brake/husky-s1-noise1-sharp-brake",
        "task_legs/husky-s1-noise1-ends",
        "task_legs/husky-s1-noise1-rrt-replan",
    ),
    "task_legs/limo-s1": (
        "task_legs/limo-s1-before",
        "task_legs/limo-s1-ends",
        "plan_success/limo-s1-fast-nstep-plan0.9",
        "task_legs/limo-s1-plan0.9-ends",
        "task_legs/limo-s1-rrt-replan",
    ),
    "task_legs/limo-s1-noise1": (
        "task_legs/limo-s1-noise1-before",
        "task_legs/limo-s1-noise1-ends",
        "task_legs/limo-s1-noise1-rrt-replan",
    ),
    "task_legs/fetch-m1": (
        "task_legs/fetch-m1-before",
        "task_legs/fetch-m1-shared-ids",
        "task_legs/fetch-m1-ends",
    ),
    "task_legs/fetch-m2": ("task_legs/fetch-m2-before", "task_legs/fetch-m2-ends"),
    "task_legs/limo-s2": (
        "car_controller/limo-s2-sharp",
        "task_legs/limo-s2-ends",
        "plan_success/limo-s2-fast-nstep-plan0.9",
        "task_legs/limo-s2-plan0.9-ends",
        "task_legs/limo-s2-rrt-replan",
    ),
    "handover_chain/limo-l1": (
        "limo_l1/limo-l1-fast-nstep",
        "handover_chain/limo-l1-chain",
        "handover_chain/limo-l1-reeval",
        "limo_l1/limo-l1-fast-nstep-plan0.9",
        "handover_chain/limo-l1-chain-plan0.9",
        "limo_l1/limo-l1-rrt-replan",
    ),
    "handover_chain/limo-l1-alone": (
        "task_legs/limo-l1-ends",
        "handover_chain/limo-l1-alone-chain",
        "handover_chain/limo-l1-alone-chain-plan0.9",
        "task_legs/limo-l1-plan0.9-moved",
        "limo_l1/limo-l1-rrt-replan",
    ),
    "handover_chain/limo-s1": (
        "task_legs/limo-s1-ends",
        "handover_chain/limo-s1-chain",
        "handover_chain/limo-s1-reeval",
        "task_legs/limo-s1-plan0.9-ends",
        "handover_chain/limo-s1-chain-plan0.9",
        "task_legs/limo-s1-rrt-replan",
    ),
    "handover_chain/limo-s1-noise1": (
        "task_legs/limo-s1-noise1-ends",
        "handover_chain/limo-s1-noise1-chain",
        "handover_chain/limo-s1-noise1-reeval",
        "handover_chain/limo-s1-noise1-chain-plan0.9",
        "task_legs/limo-s1-noise1-rrt-replan",
    ),
    "handover_chain/limo-s2": (
        "task_legs/limo-s2-ends",
        "handover_chain/limo-s2-chain",
        "task_legs/limo-s2-rrt-replan",
    ),
    "handover_chain/husky-s1-noise1": (
        "task_legs/husky-s1-noise1-ends",
        "handover_chain/husky-s1-noise1-reeval",
        "task_legs/husky-s1-noise1-rrt-replan",
    ),
    "handover_chain/limo-l2": (
        "handover_chain/limo-l2-reeval",
        "handover_chain/limo-l2-rrt-replan",
    ),
    "handover_chain/limo-l3": ("handover_chain/limo-l3-reeval",),
    "confirmed_passes/limo-s1": (
        "handover_chain/limo-s1-reeval",
        "confirmed_passes/limo-s1-confirmed",
        "handover_chain/limo-s1-chain-plan0.9",
        "task_legs/limo-s1-rrt-replan",
    ),
    "confirmed_passes/limo-s1-noise1": (
        "handover_chain/limo-s1-noise1-reeval",
        "confirmed_passes/limo-s1-noise1-confirmed",
        "handover_chain/limo-s1-noise1-chain-plan0.9",
        "task_legs/limo-s1-noise1-rrt-replan",
    ),
    "confirmed_passes/limo-s2": (
        "handover_chain/limo-s2-chain",
        "confirmed_passes/limo-s2-confirmed",
        "task_legs/limo-s2-rrt-replan",
    ),
    "confirmed_passes/limo-l1": (
        "handover_chain/limo-l1-reeval",
        "confirmed_passes/limo-l1-confirmed",
        "handover_chain/limo-l1-chain-plan0.9",
        "limo_l1/limo-l1-rrt-replan",
    ),
    "confirmed_passes/limo-l2": (
        "handover_chain/limo-l2-reeval",
        "confirmed_passes/limo-l2-confirmed",
        "handover_chain/limo-l2-rrt-replan",
    ),
    "confirmed_passes/limo-s2-noise1": (
        "confirmed_passes/limo-s2-noise1-confirmed",
        "clearance/limo-s2-noise1-rrt-replan-after",
    ),
    "confirmed_passes/limo-l3": (
        "handover_chain/limo-l3-reeval",
        "confirmed_passes/limo-l3-confirmed",
    ),
    "confirmed_passes/husky-s1-noise1": (
        "handover_chain/husky-s1-noise1-reeval",
        "confirmed_passes/husky-s1-noise1-confirmed",
        "task_legs/husky-s1-noise1-rrt-replan",
    ),
    "handover_chain/husky-s2-noise1": (
        "task_legs/husky-s2-noise1-ends",
        "handover_chain/husky-s2-noise1-reeval",
        "turn_brake/husky-s2-noise1-rrt-replan-brake",
    ),
    "other_ends/limo-s1": (
        "confirmed_passes/limo-s1-confirmed",
        "other_ends/limo-s1-other-ends",
        "task_legs/limo-s1-rrt-replan",
    ),
    "other_ends/limo-s1-noise1": (
        "confirmed_passes/limo-s1-noise1-confirmed",
        "other_ends/limo-s1-noise1-other-ends",
        "task_legs/limo-s1-noise1-rrt-replan",
    ),
    "other_ends/limo-s2": (
        "confirmed_passes/limo-s2-confirmed",
        "other_ends/limo-s2-other-ends",
        "task_legs/limo-s2-rrt-replan",
    ),
    "other_ends/limo-s2-noise1": (
        "confirmed_passes/limo-s2-noise1-confirmed",
        "other_ends/limo-s2-noise1-other-ends",
        "clearance/limo-s2-noise1-rrt-replan-after",
    ),
    "other_ends/limo-l1": (
        "confirmed_passes/limo-l1-confirmed",
        "other_ends/limo-l1-other-ends",
        "limo_l1/limo-l1-rrt-replan",
    ),
    "other_ends/limo-l2": (
        "confirmed_passes/limo-l2-confirmed",
        "other_ends/limo-l2-other-ends",
        "handover_chain/limo-l2-rrt-replan",
    ),
    "other_ends/limo-l3": (
        "confirmed_passes/limo-l3-confirmed",
        "other_ends/limo-l3-other-ends",
    ),
    "other_ends/husky-s1": (
        "task_legs/husky-s1-ends",
        "other_ends/husky-s1-other-ends",
        "turn_brake/husky-s1-rrt-replan-brake",
    ),
    "other_ends/husky-s2": (
        "task_legs/husky-s2-ends",
        "other_ends/husky-s2-other-ends",
        "turn_brake/husky-s2-rrt-replan-brake",
    ),
    "other_ends/husky-l1": ("other_ends/husky-l1-other-ends",),
    "other_ends/husky-l3": ("other_ends/husky-l3-other-ends",),
    "other_ends/husky-s2-noise1": (
        "handover_chain/husky-s2-noise1-reeval",
        "other_ends/husky-s2-noise1-other-ends",
        "turn_brake/husky-s2-noise1-rrt-replan-brake",
    ),
    "confirmed_default/husky-s1": (
        "other_ends/husky-s1-other-ends",
        "confirmed_default/husky-s1-confirmed",
        "turn_brake/husky-s1-rrt-replan-brake",
    ),
    "confirmed_default/husky-s2": (
        "other_ends/husky-s2-other-ends",
        "confirmed_default/husky-s2-confirmed",
        "turn_brake/husky-s2-rrt-replan-brake",
    ),
    "confirmed_default/husky-s1-noise1": (
        "confirmed_default/husky-s1-noise1-default",
        "confirmed_default/husky-s1-noise1-confirmed",
        "task_legs/husky-s1-noise1-rrt-replan",
    ),
    "confirmed_default/husky-s2-noise1": (
        "other_ends/husky-s2-noise1-other-ends",
        "confirmed_default/husky-s2-noise1-confirmed",
        "turn_brake/husky-s2-noise1-rrt-replan-brake",
    ),
    "confirmed_default/limo-l1": (
        "other_ends/limo-l1-other-ends",
        "handover_chain/limo-l1-chain-plan0.9",
        "confirmed_default/limo-l1-confirmed-plan0.9",
        "limo_l1/limo-l1-rrt-replan",
    ),
    "confirmed_default/limo-s1": (
        "other_ends/limo-s1-other-ends",
        "plan_success/limo-s1-fast-nstep-plan0.9",
        "confirmed_default/limo-s1-confirmed-plan0.9",
        "task_legs/limo-s1-rrt-replan",
    ),
    "confirmed_default/limo-s1-noise1": (
        "other_ends/limo-s1-noise1-other-ends",
        "plan_success/limo-s1-noise1-fast-nstep-plan0.9",
        "confirmed_default/limo-s1-noise1-confirmed-plan0.9",
        "task_legs/limo-s1-noise1-rrt-replan",
    ),
    "confirmed_default/limo-l2": (
        "other_ends/limo-l2-other-ends",
        "confirmed_default/limo-l2-confirmed-plan0.9",
        "handover_chain/limo-l2-rrt-replan",
    ),
    "confirmed_default/limo-s2": (
        "other_ends/limo-s2-other-ends",
        "confirmed_default/limo-s2-confirmed-plan0.9",
        "task_legs/limo-s2-rrt-replan",
    ),
    "confirmed_default/limo-s2-noise1": (
        "other_ends/limo-s2-noise1-other-ends",
        "confirmed_default/limo-s2-noise1-confirmed-plan0.9",
        "clearance/limo-s2-noise1-rrt-replan-after",
    ),
    "confirmed_default/fetch-m1": ("task_legs/fetch-m1-ends", "confirmed_default/fetch-m1-rerun"),
    "confirmed_default/fetch-m2": ("task_legs/fetch-m2-ends", "confirmed_default/fetch-m2-rerun"),
    "confirmed_default/limo-l3": (
        "other_ends/limo-l3-other-ends",
        "confirmed_default/limo-l3-confirmed-plan0.9",
        "confirmed_default/limo-l3-rrt-replan",
    ),
}


@pytest.mark.parametrize("table", sorted(COMPARISONS))
def test_later_comparisons_are_generated_from_their_results(table: str) -> None:
    results = ROOT / "docs" / "results"
    folders = [results / folder for folder in COMPARISONS[table]]
    assert _tool().table(folders) == (results / f"{table}.md").read_text()


def test_a_missing_folder_is_one_line_and_exit_2(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    assert _tool().main([str(tmp_path / "nothing")]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
