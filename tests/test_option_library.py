"""The option library: atomic writes, corruption detection, setting check."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from sharp_mj.core.exceptions import LibraryError
from sharp_mj.learning.library import LibraryEntry, OptionLibrary, file_sha256

SETTING = {"robot": "point", "abstraction": "abc", "noise": {"model": "gaussian", "delta": 0.5}}


def _learned(library: OptionLibrary, option_id: str, payload: bytes = b"policy") -> LibraryEntry:
    path = library.policy_path(option_id)
    path.write_bytes(payload)
    return LibraryEntry(
        option_id,
        "learned",
        guide=[[0.0, 0.0], [1.0, 0.0]],
        cost=12.0,
        success_rate=0.95,
        policy_file=str(path.relative_to(library.root)),
        policy_sha256=file_sha256(path),
    )


def test_entries_round_trip(tmp_path: Path) -> None:
    library = OptionLibrary(tmp_path / "lib", SETTING)
    library.add(_learned(library, "c0-1"))
    library.add(LibraryEntry("c1-2", "infeasible"))
    again = OptionLibrary(tmp_path / "lib", SETTING)
    assert set(again) == {"c0-1", "c1-2"}
    assert again["c0-1"].cost == 12.0 and again["c0-1"].success_rate == 0.95
    assert again["c1-2"].status == "infeasible"
    assert not again.problems


def test_a_killed_writer_leaves_a_loadable_library(tmp_path: Path) -> None:
    root = tmp_path / "lib"
    script = textwrap.dedent(
        f"""
        import sys
        from sharp_mj.learning.library import LibraryEntry, OptionLibrary
        library = OptionLibrary({str(root)!r}, {SETTING!r})
        k = 0
        while True:
            library.add(LibraryEntry(f"c{{k}}-x", "infeasible", guide=[[0.0, 0.0]] * 2000))
            if k == 20:
                print("ready", flush=True)
            k += 1
        """
    )
    writer = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    assert writer.stdout is not None
    assert writer.stdout.readline().strip() == "ready"
    time.sleep(0.2)  # the writer is in the middle of rewriting the manifest, again and again
    writer.send_signal(signal.SIGKILL)
    writer.wait()
    library = OptionLibrary(root, SETTING)
    assert not library.problems
    assert len(library) > 20
    assert all(entry.status == "infeasible" for entry in library.values())


def test_a_damaged_policy_is_detected_and_relearned(tmp_path: Path) -> None:
    library = OptionLibrary(tmp_path / "lib", SETTING)
    library.add(_learned(library, "c0-1"))
    library.add(_learned(library, "c1-0"))
    library.policy_path("c0-1").write_bytes(b"policy, but changed")
    library.policy_path("c1-0").unlink()
    with pytest.warns(UserWarning):
        again = OptionLibrary(tmp_path / "lib", SETTING)
    assert "c0-1" not in again and "c1-0" not in again
    assert any("sha256" in p for p in again.problems)
    assert any("missing" in p for p in again.problems)


def test_a_manifest_cut_in_half_is_kept_aside_and_the_library_rebuilt(tmp_path: Path) -> None:
    library = OptionLibrary(tmp_path / "lib", SETTING)
    library.add(_learned(library, "c0-1"))
    library.add(_learned(library, "c1-2", b"another policy"))
    library.add(LibraryEntry("c2-3", "infeasible"))
    text = library.manifest_path.read_text()
    library.manifest_path.write_text(text[: len(text) // 2])  # cut in half
    with pytest.warns(UserWarning, match="damaged manifest") as caught:
        again = OptionLibrary(tmp_path / "lib", SETTING)
    assert len(caught) == 1 and "\n" not in str(caught[0].message)  # one line
    assert set(again) == {"c0-1", "c1-2", "c2-3"}  # every record checked out
    assert again["c0-1"].cost == 12.0 and again["c2-3"].status == "infeasible"
    aside = tmp_path / "lib" / "manifest.json.damaged"
    assert aside.read_text() == text[: len(text) // 2]  # kept as it was, not deleted
    assert not OptionLibrary(tmp_path / "lib", SETTING).problems  # the manifest is whole again


def test_a_rebuilt_library_drops_what_does_not_check_out(tmp_path: Path) -> None:
    library = OptionLibrary(tmp_path / "lib", SETTING)
    library.add(_learned(library, "c0-1"))
    library.add(_learned(library, "c1-2"))
    library.discard("c1-2")  # discarded: its record goes too
    library.policy_path("c0-1").write_bytes(b"changed")
    library.manifest_path.write_bytes(b"\x00\xff not json")
    with pytest.warns(UserWarning, match="damaged manifest"):
        again = OptionLibrary(tmp_path / "lib", SETTING)
    assert len(again) == 0
    assert any("sha256" in p for p in again.problems)
    with pytest.warns(UserWarning, match="kept as manifest.json.damaged-2"):
        (tmp_path / "lib" / "manifest.json").write_text("[")
        OptionLibrary(tmp_path / "lib", SETTING)


def test_a_file_or_folder_in_the_wrong_place_is_refused(tmp_path: Path) -> None:
    (tmp_path / "file").write_text("x")
    with pytest.raises(LibraryError, match="not a folder"):
        OptionLibrary(tmp_path / "file", SETTING)
    (tmp_path / "lib" / "manifest.json").mkdir(parents=True)
    with pytest.raises(LibraryError, match="a folder where the manifest"):
        OptionLibrary(tmp_path / "lib", SETTING)
    (tmp_path / "lib2").mkdir()
    manifest = {"format": "sharp-mj-option-library", "setting": SETTING, "options": [1]}
    (tmp_path / "lib2" / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(LibraryError, match="'options' is not a mapping"):
        OptionLibrary(tmp_path / "lib2", SETTING)


def test_a_library_of_another_setting_is_refused(tmp_path: Path) -> None:
    library = OptionLibrary(tmp_path / "lib", SETTING)
    library.add(LibraryEntry("c0-1", "infeasible"))
    with pytest.raises(LibraryError, match="another setting"):
        OptionLibrary(tmp_path / "lib", {**SETTING, "robot": "husky"})


def test_adding_an_entry_whose_policy_does_not_match_fails(tmp_path: Path) -> None:
    library = OptionLibrary(tmp_path / "lib", SETTING)
    entry = _learned(library, "c0-1")
    library.policy_path("c0-1").write_bytes(b"other bytes")
    with pytest.raises(LibraryError, match="sha256"):
        library.add(entry)
    assert "c0-1" not in OptionLibrary(tmp_path / "lib", SETTING)
