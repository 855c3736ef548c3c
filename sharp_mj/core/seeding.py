"""Explicit, separate random streams derived from one root seed.

Each episode has one root seed. It is split with :class:`numpy.random.SeedSequence` into
independent streams, one per stochastic part of the system, so that, for example, changing the
control-noise level never changes the sampled start states. The stream of episode ``k`` and
stream ``s`` is ``SeedSequence(root_seed, spawn_key=(k, index(s)))``, which is exactly the
child ``SeedSequence(root_seed).spawn(k + 1)[k].spawn(index(s) + 1)[index(s)]``; the layout is
recorded in every replay file.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass
from typing import Final, Literal

import numpy as np

from sharp_mj.core.exceptions import ArgumentError

Stream = Literal["initial_state", "control_noise", "planner", "learning"]

STREAMS: Final[tuple[Stream, ...]] = ("initial_state", "control_noise", "planner", "learning")
"""The stream names in spawn order. Appending a stream keeps older streams unchanged."""


def _check_seed(seed: int) -> int:
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer):
        raise ArgumentError(f"a seed must be an int, got {type(seed).__name__}")
    if seed < 0:
        raise ArgumentError(f"a seed must be non-negative, got {seed}")
    return int(seed)


@dataclass(frozen=True)
class EpisodeSeeds:
    """The random streams of one episode.

    Attributes:
        root_seed: The run's root seed.
        episode: Index of the episode within the run (0 for the first reset).
    """

    root_seed: int
    episode: int = 0

    def __post_init__(self) -> None:
        _check_seed(self.root_seed)
        _check_seed(self.episode)

    def sequence(self, stream: Stream) -> np.random.SeedSequence:
        """The seed sequence of one stream of this episode."""
        if stream not in STREAMS:
            raise ArgumentError(f"unknown stream {stream!r}; choose one of: {', '.join(STREAMS)}")
        return np.random.SeedSequence(
            self.root_seed, spawn_key=(self.episode, STREAMS.index(stream))
        )

    def generator(self, stream: Stream) -> np.random.Generator:
        """A fresh generator for one stream, always in the same state for the same seeds."""
        return np.random.default_rng(self.sequence(stream))

    def int_seed(self, stream: Stream) -> int:
        """A 31-bit integer seed for one stream, for libraries that only take integers."""
        return int(self.sequence(stream).generate_state(1, dtype=np.uint32)[0] >> 1)

    def layout(self) -> dict[str, object]:
        """A JSON-serialisable description of the streams, for recordings."""
        return {
            "root_seed": self.root_seed,
            "episode": self.episode,
            "streams": {s: [self.episode, i] for i, s in enumerate(STREAMS)},
            "rule": "numpy SeedSequence(root_seed, spawn_key=(episode, stream_index))",
        }


def as_generator(rng: np.random.Generator | int | None) -> np.random.Generator:
    """Normalise a seed or generator argument to a :class:`numpy.random.Generator`.

    ``None`` gives a generator seeded from the operating system, which is not reproducible;
    callers that promise determinism pass an int or a generator.
    """
    if isinstance(rng, np.random.Generator):
        return rng
    if rng is None:
        return np.random.default_rng()
    return np.random.default_rng(_check_seed(rng))


def derive_seed(root: int, name: str) -> int:
    """A seed in ``[0, 2**31)`` for the named use of a run's root seed (e.g. ``"guide:o3"``).

    Different names give independent seeds; the same root and name always give the same one.
    """
    sequence = np.random.SeedSequence([_check_seed(root), zlib.crc32(name.encode())])
    state = sequence.generate_state(1)
    return int(state[0] >> 1)
