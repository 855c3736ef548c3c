"""The option library: learned options of one (map, robot, noise) setting, reused across tasks.

On disk a library is a folder with ``manifest.json``, ``policies/<option>.zip`` and
``records/<option>.json``. The manifest records, per option, its endpoints, its guide, its cost and
success rate, how long it trained, and the sha256 of its policy file; each option's record holds
its entry too, so that a damaged manifest can be rebuilt. Every write goes to a temporary file that
is then renamed, so a run killed at any moment leaves the previous manifest and every finished
policy intact. An entry whose policy file is missing or does not match its sha256 is reported and
dropped (the option is then learned again), never loaded blindly. A manifest that cannot be read
is kept aside as ``manifest.json.damaged`` and the library rebuilt from the records whose policies
check out.
"""

from __future__ import annotations

import json
import warnings
from collections.abc import Iterator, Mapping
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np

from sharp_mj.core.exceptions import LibraryError, LibraryWarning
from sharp_mj.core.files import atomic_write_text, file_sha256, keep_aside

FORMAT = "sharp-mj-option-library"
VERSION = 1
EntryStatus = Literal["learned", "infeasible"]
# The evaluation episodes of an entry or handover record that does not say (the episodes of
# every profile's evaluation before they were recorded).
RECORDED_EPISODES_DEFAULT = 20


@dataclass(frozen=True)
class LibraryEntry:
    """What the library knows about one option.

    Attributes:
        option_id: The option.
        status: ``"learned"`` (a policy exists) or ``"infeasible"`` (no guide, Alg. 1 line 20).
        endpoints: ``{"initiation": [...], "termination": [...], "radius": t, "allowed": [...]}``.
        guide: The guide's points.
        guide_configurations: The guide's configurations, for guides planned in configuration
            space (else empty).
        cost: Option cost for A* (mean steps of successful evaluation episodes).
        success_rate: Evaluation success rate.
        episodes: Evaluation episodes behind ``success_rate`` (0: not recorded, a library
            written before they were; read as :data:`RECORDED_EPISODES_DEFAULT`).
        training_steps: SAC steps spent.
        training_time_s: Wall time spent learning [s].
        policy_file: Policy path relative to the library folder.
        policy_sha256: Digest of the policy file.
        origin: How the policy came about (``"learned"``; later kinds such as ``"zero_shot"`` or
            ``"fine_tuned"`` use the same field).
        deferred: The policy is the best starting point (prior or follower), below the
            criterion, and SAC was deferred: a plan that keeps the option learns it.
        handovers: Per preceding option, how this option fares from the states that option
            hands over (:mod:`sharp_mj.learning.handover`): ``success_rate``, ``mean_steps``, and, where
            a fine-tuned copy takes over from it, ``policy_file`` and ``policy_sha256``.
        thorough: An infeasible option's guide search was a thorough one (more validity
            checks per attempt, ``plan(..., thorough=True)``); an ordinary search's may be tried
            again so.
    """

    option_id: str
    status: EntryStatus
    endpoints: dict[str, Any] = field(default_factory=dict)
    guide: list[list[float]] = field(default_factory=list)
    guide_configurations: list[list[float]] = field(default_factory=list)
    cost: float = float("nan")
    success_rate: float = 0.0
    episodes: int = 0
    training_steps: int = 0
    training_time_s: float = 0.0
    policy_file: str = ""
    policy_sha256: str = ""
    origin: str = "learned"
    deferred: bool = False
    handovers: dict[str, dict[str, Any]] = field(default_factory=dict)
    thorough: bool = False


class OptionLibrary(Mapping[str, LibraryEntry]):
    """A folder of learned options for one setting.

    Args:
        root: The library folder (created if missing).
        setting: Identifies the setting (robot, map, abstraction, noise, option kind, reward,
            profile); an existing folder written for another setting is refused.
    """

    def __init__(self, root: str | Path, setting: Mapping[str, Any]) -> None:
        self.root = Path(root)
        self.setting = dict(setting)
        self.problems: list[str] = []
        self._entries: dict[str, LibraryEntry] = {}
        if self.root.exists() and not self.root.is_dir():
            raise LibraryError(f"{self.root}: not a folder (an option library is one)")
        try:
            for folder in (self.root, self.root / "policies", self.records):
                folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise LibraryError(f"{self.root}: cannot create the library ({exc})") from None
        self._load()
        for problem in self.problems:
            warnings.warn(problem, LibraryWarning, stacklevel=2)

    @property
    def manifest_path(self) -> Path:
        return self.root / "manifest.json"

    @property
    def records(self) -> Path:
        """The folder of per-option records (each option's entry, for rebuilding)."""
        return self.root / "records"

    def _load(self) -> None:
        path = self.manifest_path
        if path.is_dir():
            raise LibraryError(f"{path}: a folder where the manifest file should be")
        if not path.is_file():
            return
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
            if not isinstance(data, dict):
                raise ValueError("not a JSON object")
        except (OSError, ValueError) as exc:
            aside = keep_aside(path)
            rebuilt = self._rebuild()
            self.problems.insert(
                0,
                f"{path}: damaged manifest ({exc}); kept as {aside.name}, {rebuilt} option(s) "
                f"rebuilt from {self.records.name}/",
            )
            if rebuilt:
                self._write()
            return
        if data.get("format") != FORMAT:
            raise LibraryError(f"{path}: not an option-library manifest")
        if data.get("setting") != _jsonable(self.setting):
            raise LibraryError(
                f"{path}: the library was written for another setting; use another folder "
                f"(found {data.get('setting')}, expected {_jsonable(self.setting)})"
            )
        options = data.get("options") or {}
        if not isinstance(options, dict):
            raise LibraryError(f"{path}: 'options' is not a mapping of option ids to entries")
        for option_id, raw in options.items():
            self._admit(option_id, raw, f"{path}: entry {option_id!r}")

    def _admit(self, option_id: str, raw: Any, where: str) -> bool:
        """Keep the entry ``raw`` of ``option_id`` if it is well-formed and its policy checks
        out; else note the problem (the option is learned again)."""
        try:
            if not isinstance(raw, dict):
                raise TypeError("not a mapping")
            entry = LibraryEntry(**raw)
            if entry.option_id != option_id:
                raise TypeError(f"it names option {entry.option_id!r}")
        except TypeError as exc:
            self.problems.append(f"{where} is malformed ({exc}); relearning it")
            return False
        problem = self._check(entry)
        if problem:
            self.problems.append(problem)
            return False
        self._entries[option_id] = self._checked_handovers(entry)
        return True

    def _rebuild(self) -> int:
        """Admit the options of the records folder written for this setting; how many."""
        setting = _jsonable(self.setting)
        for path in sorted(self.records.glob("*.json")):
            try:
                record = json.loads(path.read_text(encoding="utf-8"))
                entry, written_for = record["entry"], record["setting"]
            except (OSError, ValueError, KeyError, TypeError) as exc:
                self.problems.append(f"{path}: unreadable record ({exc}); relearning its option")
                continue
            if written_for == setting and isinstance(entry, dict):
                self._admit(str(entry.get("option_id")), entry, f"{path}: record")
        return len(self._entries)

    def _check(self, entry: LibraryEntry) -> str | None:
        if entry.status != "learned":
            return None
        policy = self.root / entry.policy_file
        if not entry.policy_file or not policy.is_file():
            return f"{self.root}: policy of option {entry.option_id!r} is missing; relearning it"
        if file_sha256(policy) != entry.policy_sha256:
            return f"{self.root}: policy of option {entry.option_id!r} does not match its sha256; relearning it"
        return None

    def _checked_handovers(self, entry: LibraryEntry) -> LibraryEntry:
        """``entry`` without the handovers whose fine-tuned policy is missing or damaged (they
        are checked again, not loaded)."""
        kept = {}
        for predecessor, record in entry.handovers.items():
            policy = record.get("policy_file")
            if policy and (
                not (self.root / policy).is_file()
                or file_sha256(self.root / policy) != record.get("policy_sha256")
            ):
                self.problems.append(
                    f"{self.root}: handover policy {predecessor!r} -> {entry.option_id!r} is "
                    "missing or does not match its sha256; checking it again"
                )
                continue
            kept[predecessor] = record
        return entry if len(kept) == len(entry.handovers) else replace(entry, handovers=kept)

    # -- Mapping -------------------------------------------------------------------------------
    def __getitem__(self, option_id: str) -> LibraryEntry:
        return self._entries[option_id]

    def __iter__(self) -> Iterator[str]:
        return iter(self._entries)

    def __len__(self) -> int:
        return len(self._entries)

    # -- writing -------------------------------------------------------------------------------
    def policy_path(self, option_id: str) -> Path:
        safe = "".join(c if c.isalnum() or c in "-_" else "_" for c in option_id)
        return self.root / "policies" / f"{safe}.zip"

    def handover_policy_path(self, predecessor: str, option_id: str) -> Path:
        path = self.policy_path(f"{predecessor}>{option_id}")
        return path.with_name("handover-" + path.name)

    def add_handover(self, option_id: str, predecessor: str, record: Mapping[str, Any]) -> None:
        """Record how ``option_id`` fares when ``predecessor`` hands over (a fine-tuned policy
        named in ``record`` must already be in place) and rewrite the manifest."""
        entry = self._entries[option_id]
        policy = record.get("policy_file")
        if policy and file_sha256(self.root / policy) != record.get("policy_sha256"):
            raise LibraryError(f"{self.root / policy}: does not match the recorded sha256")
        handovers = {**entry.handovers, predecessor: dict(record)}
        self._entries[option_id] = replace(entry, handovers=handovers)
        self._write(option_id)

    def add(self, entry: LibraryEntry) -> None:
        """Record ``entry`` (its policy file must already be in place) and rewrite the manifest."""
        if entry.status == "learned":
            problem = self._check(entry)
            if problem:
                raise LibraryError(problem)
        self._entries[entry.option_id] = entry
        self._write(entry.option_id)

    def discard(self, option_id: str) -> None:
        """Forget ``option_id`` (an infeasible option that has a guide after all) and rewrite the
        manifest; its policy files, if any, stay."""
        if self._entries.pop(option_id, None) is not None:
            self._write(option_id)

    def _record_path(self, option_id: str) -> Path:
        return self.records / self.policy_path(option_id).with_suffix(".json").name

    def _write(self, changed: str | None = None) -> None:
        """Rewrite the manifest, and the record of option ``changed`` (removed if it is no
        longer in the library)."""
        setting = _jsonable(self.setting)
        if changed is not None:
            record = self._record_path(changed)
            if changed in self._entries:
                entry = _jsonable(asdict(self._entries[changed]))
                text = json.dumps({"setting": setting, "entry": entry}, allow_nan=True)
                atomic_write_text(record, text)
            else:
                record.unlink(missing_ok=True)
        payload = {
            "format": FORMAT,
            "version": VERSION,
            "setting": setting,
            "options": {k: _jsonable(asdict(v)) for k, v in sorted(self._entries.items())},
        }
        atomic_write_text(self.manifest_path, json.dumps(payload, indent=1, allow_nan=True))


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, np.generic):
        return value.item()
    return value
