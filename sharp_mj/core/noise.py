"""Injected control noise: the delta-compliant controller of the paper (Sec. 3.4).

A control action ``u`` is an intended change of the configuration; the controller is handed the
perturbed target ``x + u + n``, where ``n`` lies in the support ball of radius ``delta``. The radius
is expressed as a fraction of the robot's per-step action bound, per degree of freedom, so that
``delta = 0.5`` means "up to half a maximal step in every direction". In normalised coordinates
(each DOF divided by its step bound) the support is the ball of radius ``delta``; for a robot whose
bounds are equal in every DOF (the point robot) it is a true Euclidean ball.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sharp_mj.core.exceptions import ArgumentError, UnknownNameError


class NoiseModel(abc.ABC):
    """A distribution on the closed unit ball of R^d."""

    name: ClassVar[str]

    @abc.abstractmethod
    def sample_unit(self, rng: np.random.Generator, dim: int) -> NDArray[np.float64]:
        """One sample from the unit ball in ``dim`` dimensions."""

    @abc.abstractmethod
    def mean_squared_radius(self, dim: int) -> float:
        """E[|z|^2] of a sample, used to check noise statistics."""


@dataclass(frozen=True)
class UniformBall(NoiseModel):
    """Uniform over the unit ball."""

    name: ClassVar[str] = "uniform_ball"

    def sample_unit(self, rng: np.random.Generator, dim: int) -> NDArray[np.float64]:
        direction = rng.standard_normal(dim)
        norm = float(np.linalg.norm(direction))
        if norm == 0.0:  # probability zero, but never divide by it
            return np.zeros(dim)
        return direction / norm * rng.random() ** (1.0 / dim)

    def mean_squared_radius(self, dim: int) -> float:
        return dim / (dim + 2.0)


@dataclass(frozen=True)
class TruncatedGaussian(NoiseModel):
    """An isotropic Gaussian with standard deviation ``sigma`` per axis, truncated to the ball.

    Sampled by rejection, in batches, so the number of draws taken from the generator depends
    only on the generator's state.
    """

    sigma: float = 0.5
    name: ClassVar[str] = "truncated_gaussian"

    def __post_init__(self) -> None:
        if not np.isfinite(self.sigma) or self.sigma <= 0:
            raise ArgumentError(f"sigma must be positive and finite, got {self.sigma}")

    def sample_unit(self, rng: np.random.Generator, dim: int) -> NDArray[np.float64]:
        while True:
            batch = rng.standard_normal((16, dim)) * self.sigma
            inside = np.einsum("ij,ij->i", batch, batch) <= 1.0
            first = int(inside.argmax())
            if inside[first]:
                return batch[first]

    def mean_squared_radius(self, dim: int) -> float:
        from scipy import stats

        # |z|^2 / sigma^2 is chi-square(dim), truncated at 1 / sigma^2.
        limit = 1.0 / self.sigma**2
        chi2 = stats.chi2(dim)
        num = dim * stats.chi2(dim + 2).cdf(limit)  # E[X 1{X<=c}] = d * F_{d+2}(c)
        return float(self.sigma**2 * num / chi2.cdf(limit))


NOISE_MODELS: dict[str, type[NoiseModel]] = {
    UniformBall.name: UniformBall,
    TruncatedGaussian.name: TruncatedGaussian,
}


def noise_model(name: str) -> NoiseModel:
    """The noise model registered under ``name``."""
    try:
        return NOISE_MODELS[name]()
    except KeyError:
        raise UnknownNameError("noise model", name, NOISE_MODELS) from None


@dataclass(frozen=True)
class ControlNoise:
    """Perturbs intended targets ``x + u`` within a support of radius ``delta``.

    Attributes:
        delta: Support radius as a fraction of the per-step action bound (0 disables noise).
        step_bound: Per-DOF step bound of the robot, in configuration units.
        model: The distribution on the unit ball.
    """

    delta: float
    step_bound: NDArray[np.float64]
    model: NoiseModel = field(default_factory=TruncatedGaussian)
    _radius: NDArray[np.float64] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not np.isfinite(self.delta) or self.delta < 0:
            raise ArgumentError(f"noise delta must be a finite number >= 0, got {self.delta}")
        bound = np.asarray(self.step_bound, dtype=float)
        if bound.ndim != 1 or not np.all(np.isfinite(bound)) or np.any(bound <= 0):
            raise ArgumentError(f"step bounds must be positive and finite, got {self.step_bound}")
        object.__setattr__(self, "step_bound", bound)
        object.__setattr__(self, "_radius", self.delta * bound)

    @property
    def support_radius(self) -> NDArray[np.float64]:
        """Per-DOF semi-axes of the support, in configuration units."""
        return self._radius.copy()

    def sample(self, rng: np.random.Generator) -> NDArray[np.float64]:
        """One perturbation, in configuration units."""
        unit = self.model.sample_unit(rng, self.step_bound.size)
        return unit * self._radius

    def perturb(self, target: ArrayLike, rng: np.random.Generator) -> NDArray[np.float64]:
        """``target`` plus one perturbation (a copy; the input is not modified)."""
        target = np.asarray(target, dtype=float)
        if self.delta == 0.0:
            return target.copy()
        return target + self.sample(rng)
