"""JSON form of the run events, and the JSON schemas of the MCAP channels that carry them.

Floats are written with Python's shortest round-trip representation, so ``qpos``, ``qvel``,
actions and targets read back bit for bit (``sharp replay verify`` depends on it).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sharp_mj.core.events import (
    EpisodeEnded,
    EpisodeStarted,
    GuideComputed,
    OptionSwitched,
    PlanComputed,
    RecoveryPlanned,
    RunEnded,
    StepTaken,
)
from sharp_mj.core.exceptions import RecordingError
from sharp_mj.core.seeding import EpisodeSeeds

_NUMBERS = {"type": "array", "items": {"type": "number"}}
_OPTION = {"type": ["string", "null"]}


def _schema(title: str, properties: Mapping[str, Any]) -> dict[str, Any]:
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": title,
        "type": "object",
        "properties": dict(properties),
        "required": list(properties),
    }


SCHEMAS: dict[str, dict[str, Any]] = {
    "sharp_mj.Step": _schema(
        "sharp_mj.Step",
        {
            "episode": {"type": "integer"},
            "step": {"type": "integer", "description": "index of the action, 0 for the first"},
            "sim_time": {"type": "number", "description": "simulation time after the step [s]"},
            "action": _NUMBERS | {"description": "control action u, as given"},
            "target": _NUMBERS | {"description": "noisy target handed to the controller"},
            "qpos": _NUMBERS | {"description": "qpos after the step"},
            "qvel": _NUMBERS | {"description": "qvel after the step"},
            "configuration": _NUMBERS,
            "reward": {"type": "number"},
            "done": {"type": "boolean"},
            "option_id": _OPTION,
            "distance_to_goal": {"type": "number", "description": "[m]"},
        },
    ),
    "sharp_mj.EpisodeStart": _schema(
        "sharp_mj.EpisodeStart",
        {
            "episode": {"type": "integer"},
            "kind": {"enum": ["training", "evaluation", "execution"]},
            "seeds": {"type": "object", "description": "EpisodeSeeds layout"},
            "environment": {"type": "object", "description": "{robot, env, task_kwargs}"},
            "option_id": _OPTION,
            "qpos": _NUMBERS,
            "qvel": _NUMBERS,
            "configuration": _NUMBERS,
            "noise": {"type": "object"},
        },
    ),
    "sharp_mj.EpisodeEnd": _schema(
        "sharp_mj.EpisodeEnd",
        {
            "episode": {"type": "integer"},
            "status": {"type": "string"},
            "steps": {"type": "integer"},
            "total_reward": {"type": "number"},
        },
    ),
    "sharp_mj.OptionSwitch": _schema(
        "sharp_mj.OptionSwitch",
        {
            "episode": {"type": "integer"},
            "step": {"type": "integer"},
            "option_id": {"type": "string"},
            "previous": _OPTION,
        },
    ),
    "sharp_mj.Recovery": _schema(
        "sharp_mj.Recovery",
        {
            "episode": {"type": "integer"},
            "step": {"type": "integer"},
            "reason": {"type": "string", "enum": ["drift", "no_progress"]},
            "state": {"type": "integer"},
            "option_ids": {
                "type": "array",
                "items": {"type": "string"},
                "description": "the new plan; empty when none was found",
            },
        },
    ),
    "sharp_mj.Plan": _schema(
        "sharp_mj.Plan",
        {"option_ids": {"type": "array", "items": {"type": "string"}}, "cost": {"type": "number"}},
    ),
    "sharp_mj.Guide": _schema(
        "sharp_mj.Guide",
        {
            "option_id": {"type": "string"},
            "points": {"type": "array", "items": _NUMBERS, "description": "(n, d) configurations"},
        },
    ),
    "sharp_mj.Abstraction": _schema(
        "sharp_mj.Abstraction",
        {
            "resolution": {"type": "number", "description": "[m] per label cell"},
            "origin": _NUMBERS,
            "shape": {"type": "array", "items": {"type": "integer"}},
            "region_centroids": {"type": "array", "items": _NUMBERS},
            "endpoints": {"type": "array", "items": _NUMBERS},
        },
    ),
    "sharp_mj.Scene": _schema(
        "sharp_mj.Scene",
        {
            "name": {"type": "string"},
            "robot": {"type": "string"},
            "bounds": _NUMBERS,
            "world_xml": {"type": "string", "description": "name of the MJCF attachment"},
            "mjcf_sha256": {"type": "string"},
        },
    ),
    "sharp_mj.RunEnd": _schema("sharp_mj.RunEnd", {"summary": {"type": "object"}}),
}


def dumps(payload: Mapping[str, Any]) -> bytes:
    return json.dumps(payload, separators=(",", ":"), allow_nan=True).encode()


def _floats(values: NDArray[np.float64]) -> list[float]:
    return np.asarray(values, dtype=np.float64).ravel().tolist()  # type: ignore[no-any-return]


def _array(values: Any) -> NDArray[np.float64]:
    return np.asarray(values, dtype=np.float64)


# -- encode ---------------------------------------------------------------------------------------
def encode_step(e: StepTaken) -> dict[str, Any]:
    return {
        "episode": e.episode,
        "step": e.step,
        "sim_time": float(e.sim_time),
        "action": _floats(e.action),
        "target": _floats(e.target),
        "qpos": _floats(e.qpos),
        "qvel": _floats(e.qvel),
        "configuration": _floats(e.configuration),
        "reward": float(e.reward),
        "done": bool(e.done),
        "option_id": e.option_id,
        "distance_to_goal": float(e.distance_to_goal),
    }


def encode_start(e: EpisodeStarted) -> dict[str, Any]:
    return {
        "episode": e.episode,
        "kind": e.kind,
        "seeds": e.seeds.layout(),
        "environment": dict(e.environment),
        "option_id": e.option_id,
        "qpos": _floats(e.qpos),
        "qvel": _floats(e.qvel),
        "configuration": _floats(e.configuration),
        "noise": dict(e.noise),
    }


def encode_end(e: EpisodeEnded) -> dict[str, Any]:
    return {
        "episode": e.episode,
        "status": e.status,
        "steps": e.steps,
        "total_reward": float(e.total_reward),
    }


def encode_switch(e: OptionSwitched) -> dict[str, Any]:
    return {"episode": e.episode, "step": e.step, "option_id": e.option_id, "previous": e.previous}


def encode_recovery(e: RecoveryPlanned) -> dict[str, Any]:
    return {
        "episode": e.episode,
        "step": e.step,
        "reason": e.reason,
        "state": e.state,
        "option_ids": list(e.option_ids),
    }


def encode_plan(e: PlanComputed) -> dict[str, Any]:
    return {"option_ids": list(e.option_ids), "cost": float(e.cost)}


def encode_guide(e: GuideComputed) -> dict[str, Any]:
    return {"option_id": e.option_id, "points": np.asarray(e.points, dtype=float).tolist()}


# -- decode ---------------------------------------------------------------------------------------
def _field(payload: Mapping[str, Any], key: str, what: str) -> Any:
    try:
        return payload[key]
    except (KeyError, TypeError):
        raise RecordingError(f"a {what} message lacks the field {key!r}") from None


def decode_step(p: Mapping[str, Any]) -> StepTaken:
    f = _field
    return StepTaken(
        episode=int(f(p, "episode", "step")),
        step=int(f(p, "step", "step")),
        sim_time=float(f(p, "sim_time", "step")),
        action=_array(f(p, "action", "step")),
        target=_array(f(p, "target", "step")),
        qpos=_array(f(p, "qpos", "step")),
        qvel=_array(f(p, "qvel", "step")),
        configuration=_array(f(p, "configuration", "step")),
        reward=float(f(p, "reward", "step")),
        done=bool(f(p, "done", "step")),
        option_id=p.get("option_id"),
        distance_to_goal=float(p.get("distance_to_goal", np.nan)),
    )


def decode_start(p: Mapping[str, Any]) -> EpisodeStarted:
    seeds = _field(p, "seeds", "episode start")
    return EpisodeStarted(
        episode=int(_field(p, "episode", "episode start")),
        kind=_field(p, "kind", "episode start"),
        seeds=EpisodeSeeds(int(seeds["root_seed"]), int(seeds["episode"])),
        environment=dict(_field(p, "environment", "episode start")),
        option_id=p.get("option_id"),
        qpos=_array(_field(p, "qpos", "episode start")),
        qvel=_array(_field(p, "qvel", "episode start")),
        configuration=_array(_field(p, "configuration", "episode start")),
        noise=dict(p.get("noise", {})),
    )


def decode_end(p: Mapping[str, Any]) -> EpisodeEnded:
    return EpisodeEnded(
        int(_field(p, "episode", "episode end")),
        str(_field(p, "status", "episode end")),
        int(_field(p, "steps", "episode end")),
        float(_field(p, "total_reward", "episode end")),
    )


def decode_switch(p: Mapping[str, Any]) -> OptionSwitched:
    return OptionSwitched(
        int(_field(p, "episode", "option switch")),
        int(_field(p, "step", "option switch")),
        str(_field(p, "option_id", "option switch")),
        p.get("previous"),
    )


def decode_recovery(p: Mapping[str, Any]) -> RecoveryPlanned:
    return RecoveryPlanned(
        int(_field(p, "episode", "recovery")),
        int(_field(p, "step", "recovery")),
        str(_field(p, "reason", "recovery")),
        int(_field(p, "state", "recovery")),
        tuple(str(o) for o in _field(p, "option_ids", "recovery")),
    )


def decode_plan(p: Mapping[str, Any]) -> PlanComputed:
    return PlanComputed(tuple(_field(p, "option_ids", "plan")), float(_field(p, "cost", "plan")))


def decode_guide(p: Mapping[str, Any]) -> GuideComputed:
    points = np.asarray(_field(p, "points", "guide"), dtype=float)
    return GuideComputed(str(_field(p, "option_id", "guide")), points.reshape(len(points), -1))


def decode_run_end(p: Mapping[str, Any]) -> RunEnded:
    return RunEnded(dict(_field(p, "summary", "run end")))
