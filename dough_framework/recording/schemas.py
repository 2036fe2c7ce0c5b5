"""JSON Schemas (draft 2020-12) of the ``dough.*`` JSON channels, embedded in every
recording so that viewers (Foxglove's Plot and Raw Messages panels) and standard
validators know every field, its type and which are always there.

A value that may be missing is written as ``null`` (``None``, and non-finite floats:
JSON has no NaN). ``tests/test_recording_schemas.py`` validates every message of a real
recording against these with the ``jsonschema`` package.
"""

from __future__ import annotations

from typing import Any

DIALECT = "https://json-schema.org/draft/2020-12/schema"

_NUMBER = {"type": "number"}
_NUMBER_OR_NULL = {"type": ["number", "null"]}
_INTEGER = {"type": "integer"}
_STRING = {"type": "string"}
_STRING_OR_NULL = {"type": ["string", "null"]}
_BOOLEAN = {"type": "boolean"}


def _array(items: dict[str, Any], n: int | None = None) -> dict[str, Any]:
    out: dict[str, Any] = {"type": "array", "items": items}
    if n is not None:
        out |= {"minItems": n, "maxItems": n}
    return out


def _object(
    properties: dict[str, Any], description: str = "", *, optional: tuple[str, ...] = ()
) -> dict[str, Any]:
    """An object with exactly ``properties``, all required but ``optional``."""
    out: dict[str, Any] = {"type": "object"}
    if description:
        out["description"] = description
    out["properties"] = properties
    out["required"] = [name for name in properties if name not in optional]
    out["additionalProperties"] = False
    return out


_XY = _array(_NUMBER, 2)
_XYZ = _array(_NUMBER, 3)
_OUTLINE = {**_array(_XY), "description": "polygon in the base frame, metres"}
_MAP = {"type": "object"}  # free-form data (a resolved config, detection params)

_PLUGIN = _object(
    {
        "kind": _STRING,
        "name": _STRING,
        "provider": _STRING,
        "distribution": _STRING,
        "version": _STRING,
    }
)
_STROKE = _object(
    {
        "kind": {"enum": ["roll", "shrink_forward", "shrink_side"]},
        "start": _XYZ,
        "end": _XYZ,
        "yaw": {**_NUMBER, "description": "direction of motion S -> E, radians"},
        "pin_along_motion": _BOOLEAN,
    },
    "the motion sent to the actuator (xy on the plate and end-effector z, metres)",
)
_PLAN = _object(
    {
        "start": {**_XYZ, "description": "S: xy and the dough height there, metres"},
        "end": {**_XYZ, "description": "E, metres"},
        "stroke": _STROKE,
        "predicted_iou": {**_NUMBER_OR_NULL, "description": "what a model-based policy expects"},
        "estimates": {"type": "object", "additionalProperties": _NUMBER_OR_NULL},
    },
    optional=("predicted_iou", "estimates"),  # absent in recordings made before them
)
_ROLL_RESULT = _object(
    {
        "ok": _BOOLEAN,
        "duration_s": _NUMBER,
        "reason": _STRING,
        "press_force_n": _NUMBER_OR_NULL,
        "pin_bottom_z": _NUMBER_OR_NULL,
    }
)

#: Schema name -> JSON Schema of the channel's messages.
SCHEMAS: dict[str, dict[str, Any]] = {
    "dough.Run": _object(
        {
            "format_version": _INTEGER,
            "seed": _INTEGER,
            "config": {**_MAP, "description": "the resolved run config"},
            "plugins": _array(_PLUGIN),
            "start_time_ns": {**_INTEGER, "description": "offset of every message time"},
        },
        "the run header",
        optional=("start_time_ns",),  # absent in recordings made before it
    ),
    "dough.Target": _object(
        {
            "name": _STRING,
            "outline": _OUTLINE,
            "center": {**_XY, "description": "base frame, metres"},
            "params": {**_MAP, "description": "detection params (center_px, radius_px, ...)"},
        },
        "the target shape",
    ),
    "dough.Frame": _object(
        {
            "index": _INTEGER,
            "stamp": {**_NUMBER, "description": "actuator clock, seconds"},
            "depth": _BOOLEAN,
            "points": _BOOLEAN,
            "intrinsics": _BOOLEAN,
            "depth_scale": {**_NUMBER_OR_NULL, "description": "metres per depth unit"},
            "camera_to_base": {
                "type": ["array", "null"],
                "items": _array(_NUMBER, 4),
                "minItems": 4,
                "maxItems": 4,
                "description": "the exact 4x4 extrinsic",
            },
            "tactile_n": {**_NUMBER_OR_NULL, "description": "tactile force, newtons"},
            "tactile_saturated": {
                **_BOOLEAN,
                "description": "the sensor was at full scale: tactile_n is a lower bound",
            },
            "source": _STRING,
        },
        "what a capture holds (the images follow on /camera/*)",
        optional=("tactile_saturated",),  # recordings before it lack it: read as false
    ),
    "dough.Observation": _object(
        {
            "frame_index": _INTEGER,
            "n_fragments": _INTEGER,
            "fragment_areas_m2": _array(_NUMBER),
            "outline": _OUTLINE,
        },
        "what perception saw",
    ),
    "dough.Metrics": _object(
        {
            "iteration": _INTEGER,
            "time_s": _NUMBER,
            "iou": {**_NUMBER_OR_NULL, "description": "IoU the loop decides on"},
            "iou_px": {**_NUMBER_OR_NULL, "description": "the paper's pixel IoU"},
            "max_height": {**_NUMBER_OR_NULL, "description": "metres"},
            "chamfer": {**_NUMBER_OR_NULL, "description": "metres"},
            "dough_area_m2": _NUMBER_OR_NULL,
            "n_fragments": _INTEGER,
        },
        "an iteration's metrics (null: not measurable in that frame)",
    ),
    "dough.Plan": _object(
        {
            "iteration": _INTEGER,
            "frame_index": {"type": ["integer", "null"]},
            "time_s": _NUMBER,
            "height_at_s": {**_NUMBER_OR_NULL, "description": "metres"},
            "plan": {"anyOf": [_PLAN, {"type": "null"}]},
            "stop_reason": _STRING_OR_NULL,
            "error": _STRING_OR_NULL,
        },
        "the iteration record",
    ),
    "dough.Roll": _object(
        {"iteration": _INTEGER, "result": _ROLL_RESULT}, "what the actuator reported"
    ),
    "dough.End": _object({"stop_reason": _STRING, "iterations": _INTEGER}, "why the run ended"),
}


def schema(name: str) -> dict[str, Any]:
    """The complete schema document of ``name`` (dialect and title included)."""
    return {"$schema": DIALECT, "title": name, **SCHEMAS[name]}
