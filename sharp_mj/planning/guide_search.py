"""The guides of a solve's options: planned once each, before any of a plan's options is learned,
and searched for again, thoroughly, when no plan is left without them.

An option without a guide is infeasible (Algorithm 1, lines 19-21): it is recorded so in the
library, which every later plan of the setting then goes around.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from sharp_mj.core.events import GuideComputed, Recorder
from sharp_mj.core.seeding import derive_seed
from sharp_mj.learning.library import LibraryEntry, OptionLibrary
from sharp_mj.options.endpoints import Option
from sharp_mj.options.guide import Guide, GuidePlanner
from sharp_mj.planning.clock import Clock
from sharp_mj.planning.result import SolveResult


class GuideSearch:
    """Guides of one solve's options.

    Args:
        planner: The guide planner (planar or arm).
        library: The option library of the setting (infeasible options are recorded there).
        seed: The solve's root seed (each option's search has its own seed from it).
        clock: Budget and stage times.
        recorder: Receives a :class:`~sharp_mj.core.events.GuideComputed` per guide.
        progress: Called with one-line progress messages.
    """

    def __init__(
        self,
        planner: GuidePlanner,
        library: OptionLibrary,
        *,
        seed: int,
        clock: Clock,
        recorder: Recorder,
        progress: Callable[[str], None],
    ) -> None:
        self.planner = planner
        self.library = library
        self.seed = seed
        self.clock = clock
        self.recorder = recorder
        self.progress = progress
        self._guides: dict[str, Guide] = {}  # planned in this solve, not yet learned

    def plan_guides(self, chain: list[Option], result: SolveResult) -> list[Option]:
        """Plan the guides of the chain's options that the library lacks, before any of them is
        learned, and return those that have none (recorded infeasible): a plan through one is
        replaced before options are learned for it (docs/planning.md)."""
        missing = []
        for option in chain:
            if option.id in self.library or option.id in self._guides:
                continue
            self.clock.check()
            if self.guide(option, result) is None:
                missing.append(option)
        return missing

    def search_again(self, options: list[Option], result: SolveResult) -> list[str]:
        """Search thoroughly for the guides of ``options`` (one plan's, infeasible after an
        ordinary search) in turn, up to the first that has none, and return the ids of those
        found: they leave the library and are learned as new options. The one not found stays
        infeasible, recorded as searched thoroughly; the plan is then lost, and the options
        after it are left for the next plan."""
        found = []
        for option in options:
            self.clock.check()
            self.progress(f"  {option.id}: searching for a guide again, thoroughly")
            if self.guide(option, result, thorough=True) is None:
                break
            self.library.discard(option.id)
            if option.id in result.options_infeasible:
                result.options_infeasible.remove(option.id)
            found.append(option.id)
        return found

    def guide(self, option: Option, result: SolveResult, *, thorough: bool = False) -> Guide | None:
        """The option's guide; ``None`` (and the option recorded infeasible, ``thorough`` as the
        search was) when there is none."""
        if option.id in self._guides:
            return self._guides[option.id]
        t = time.monotonic()
        seed = derive_seed(self.seed, f"guide:{option.id}")
        guide = self.planner.plan(option, seed=seed, thorough=thorough)
        self.clock.timed("guides", t)
        if guide is None:
            entry = LibraryEntry(
                option.id, "infeasible", endpoints=endpoints(option), thorough=thorough
            )
            self.library.add(entry)
            if option.id not in result.options_infeasible:
                result.options_infeasible.append(option.id)
            self.progress(f"  {option.id}: no guide, option infeasible; replanning")
            return None
        # The event carries configurations (the sinks place them); a guide planned in the plane
        # only has positions, which are the point robot's configurations.
        configurations = guide.configurations if guide.configurations is not None else guide.points
        self.recorder.emit(GuideComputed(option.id, configurations))
        self._guides[option.id] = guide
        return guide


def endpoints(option: Option) -> dict[str, Any]:
    """An option's endpoints as the library records them."""
    return {
        "kind": option.kind,
        "states": list(option.states),
        "initiation": list(option.initiation.center),
        "termination": list(option.termination.center),
        "radius": option.termination.radius,
        "allowed": list(option.allowed),
    }


__all__ = ["GuideSearch", "endpoints"]
