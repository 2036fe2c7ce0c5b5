"""Every JSON message of a real recording validates against the JSON Schema embedded in
the file (checked by the standard ``jsonschema`` validator, read with ``mcap``'s own
reader), and is strict JSON (no NaN or Infinity, which viewers refuse)."""

from __future__ import annotations

import json
import warnings
from collections import Counter
from pathlib import Path
from typing import Any

import pytest
from jsonschema import Draft202012Validator
from mcap.reader import make_reader

from dough_framework.app import compose_config
from dough_framework.kernel import run_episode
from dough_framework.plugin_manager import build_plugin_manager
from dough_framework.recording.format import JSON_TOPICS, dumps

FIXTURES = sorted((Path(__file__).resolve().parents[1] / "recordings").glob("*.mcap"))


@pytest.fixture(scope="module")
def real_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A short simulated run, recorded by the recorder observer."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        pm = build_plugin_manager()
    folder = tmp_path_factory.mktemp("schemas")
    overrides = ["+resolution=qvga", "max_rolls=3", "observers=[recorder]", "shrink=side"]
    run_episode(compose_config(overrides, pm), folder, pm)
    return folder / "recording.mcap"


def _strict(text: str) -> Any:
    def refuse(name: str) -> None:
        raise ValueError(f"{name} is not JSON")

    return json.loads(text, parse_constant=refuse)


def validate_all(path: Path) -> Counter[str]:
    """Validate every JSON message of ``path``; the count per topic."""
    counts: Counter[str] = Counter()
    validators: dict[int, Draft202012Validator] = {}
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            if channel.message_encoding != "json":
                continue
            assert schema is not None and schema.encoding == "jsonschema"
            if schema.id not in validators:
                document = json.loads(schema.data)
                Draft202012Validator.check_schema(document)
                assert document["properties"] and document["required"], schema.name
                validators[schema.id] = Draft202012Validator(document)
            validators[schema.id].validate(_strict(message.data.decode()))
            counts[channel.topic] += 1
    return counts


def test_every_message_of_a_real_run_matches_its_schema(real_run: Path) -> None:
    counts = validate_all(real_run)
    assert set(counts) == set(JSON_TOPICS)  # all eight channels, each with a schema
    assert counts["/dough/metrics"] == counts["/dough/plan"] == counts["/dough/frame"]


def test_metrics_fields_are_typed_numbers_for_plots(real_run: Path) -> None:
    with open(real_run, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    metrics = next(s for s in summary.schemas.values() if s.name == "dough.Metrics")
    properties = json.loads(metrics.data)["properties"]
    for field in ("iou", "iou_px", "max_height", "chamfer", "dough_area_m2"):
        assert "number" in properties[field]["type"]
    assert properties["iteration"]["type"] == "integer"


@pytest.mark.parametrize("path", FIXTURES, ids=[p.stem for p in FIXTURES])
def test_older_fixtures_still_validate_where_their_schema_says(path: Path) -> None:
    """The fixtures predate the schemas (theirs are empty objects): their messages
    validate against today's schemas, apart from the plan fields added since."""
    from dough_framework.recording.schemas import schema

    with open(path, "rb") as f:
        for _, channel, message in make_reader(f).iter_messages(topics=list(JSON_TOPICS)):
            value = json.loads(message.data)
            Draft202012Validator(schema(JSON_TOPICS[channel.topic])).validate(value)


def test_non_finite_floats_are_written_as_null() -> None:
    value = {"a": float("nan"), "b": [1.0, float("inf")], "c": 2.5}
    assert _strict(dumps(value).decode()) == {"a": None, "b": [1.0, None], "c": 2.5}
