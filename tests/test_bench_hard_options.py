"""The hard-option set grows by settings without picking the others again."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from sharp_mj.core.exceptions import SharpError
from tests.tool_scripts import load_tool


def test_collecting_a_setting_keeps_the_others_with_their_commits(tmp_path: Path) -> None:
    tool = load_tool("bench_hard_options")
    out = tmp_path / "options.json"
    assert tool.kept_entries(out, ["fetch/m1"]) == []
    entries = [
        {"setting": "limo/s1", "option": "c0-1", "follower": 0.5},
        {"setting": "husky/s1@1.0", "option": "c3-8", "follower": 0.8, "commit": "def5678"},
    ]
    out.write_text(json.dumps({"hard": [0.3, 0.9], "episodes": 20, "commit": "abc1234",
                               "options": entries}))  # fmt: skip
    kept = tool.kept_entries(out, ["fetch/m1"])
    assert [(e["option"], e["commit"]) for e in kept] == [("c0-1", "abc1234"), ("c3-8", "def5678")]
    assert [e["setting"] for e in tool.kept_entries(out, ["limo/s1"])] == ["husky/s1@1.0"]


def test_a_damaged_options_file_is_named_and_kept(tmp_path: Path) -> None:
    tool = load_tool("bench_hard_options")
    out = tmp_path / "options.json"
    out.write_text('{"options": [{"sett')
    with pytest.raises(SharpError, match=str(out)):
        tool.collect(["fetch/m1"], out)
    assert out.read_text() == '{"options": [{"sett'
