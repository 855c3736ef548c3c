"""Control-noise models and the separation of random streams."""

from __future__ import annotations

import numpy as np
import pytest

from sharp_mj.core.exceptions import UnknownNameError
from sharp_mj.core.noise import ControlNoise, TruncatedGaussian, UniformBall, noise_model
from sharp_mj.core.seeding import STREAMS, EpisodeSeeds, as_generator


@pytest.mark.parametrize("model", [UniformBall(), TruncatedGaussian(), TruncatedGaussian(0.3)])
@pytest.mark.parametrize("dim", [2, 3, 8])
def test_noise_statistics_match_the_model(model, dim: int) -> None:
    rng = np.random.default_rng(0)
    bound = np.linspace(0.05, 0.3, dim)
    noise = ControlNoise(0.5, bound, model)
    samples = np.array([noise.sample(rng) for _ in range(4000)])
    unit = samples / noise.support_radius
    radius2 = np.einsum("ij,ij->i", unit, unit)
    assert radius2.max() <= 1.0 + 1e-12, "a sample left the support ball"
    np.testing.assert_allclose(unit.mean(axis=0), 0.0, atol=0.05)
    expected = model.mean_squared_radius(dim)
    assert radius2.mean() == pytest.approx(expected, rel=0.05)


def test_truncated_gaussian_formula_against_monte_carlo() -> None:
    model = TruncatedGaussian(0.5)
    rng = np.random.default_rng(1)
    z = rng.standard_normal((400_000, 3)) * 0.5
    r2 = np.einsum("ij,ij->i", z, z)
    assert model.mean_squared_radius(3) == pytest.approx(r2[r2 <= 1].mean(), rel=0.01)


def test_zero_noise_is_exact_and_perturb_copies() -> None:
    noise = ControlNoise(0.0, np.array([0.1, 0.1]))
    target = np.array([1.0, 2.0])
    out = noise.perturb(target, np.random.default_rng(0))
    np.testing.assert_array_equal(out, target)
    assert out is not target


@pytest.mark.parametrize("delta", [-0.1, float("nan"), float("inf")])
def test_invalid_delta(delta: float) -> None:
    with pytest.raises(ValueError, match="delta"):
        ControlNoise(delta, np.array([0.1]))


def test_invalid_bounds_and_names() -> None:
    with pytest.raises(ValueError, match="step bounds"):
        ControlNoise(0.5, np.array([0.1, 0.0]))
    with pytest.raises(UnknownNameError, match="truncated_gaussian"):
        noise_model("gaussian")


def test_streams_are_reproducible_and_distinct() -> None:
    a, b = EpisodeSeeds(7, 3), EpisodeSeeds(7, 3)
    draws = {s: a.generator(s).random(4) for s in STREAMS}
    for s in STREAMS:
        np.testing.assert_array_equal(draws[s], b.generator(s).random(4))
    values = [tuple(v) for v in draws.values()]
    assert len(set(values)) == len(STREAMS)
    assert not np.array_equal(
        EpisodeSeeds(7, 4).generator("control_noise").random(4), draws["control_noise"]
    )
    assert not np.array_equal(
        EpisodeSeeds(8, 3).generator("control_noise").random(4), draws["control_noise"]
    )


def test_streams_match_the_documented_spawn_tree() -> None:
    seeds = EpisodeSeeds(11, 2)
    child = np.random.SeedSequence(11).spawn(3)[2].spawn(4)[3]
    np.testing.assert_array_equal(
        np.random.default_rng(child).random(3), seeds.generator("learning").random(3)
    )
    assert seeds.layout()["streams"]["learning"] == [2, 3]


def test_seed_validation() -> None:
    with pytest.raises(ValueError):
        EpisodeSeeds(-1)
    with pytest.raises(TypeError):
        EpisodeSeeds(1.5)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="unknown stream"):
        EpisodeSeeds(1).generator("sensors")  # type: ignore[arg-type]
    gen = np.random.default_rng(0)
    assert as_generator(gen) is gen
    np.testing.assert_array_equal(as_generator(5).random(2), np.random.default_rng(5).random(2))
