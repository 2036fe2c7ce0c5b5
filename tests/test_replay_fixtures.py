"""Regression: every fixture in recordings/ replays through today's perception and
planning without a divergence, and the fixtures cover every built-in policy and all
three materials. When a change of behaviour is intended, refresh the fixtures
(docs/RECORDINGS.md)."""

from __future__ import annotations

from pathlib import Path

import pytest

from dough_framework.plugin_manager import DoughPluginManager, build_plugin_manager
from dough_framework.recording.reader import read_recording
from dough_framework.workflows.replay import check_replay

RECORDINGS = Path(__file__).resolve().parents[1] / "recordings"
FIXTURES = sorted(RECORDINGS.glob("*.mcap"))
MATERIALS = {"play_doh", "plasticine", "kinetic_sand"}
REFRESH = "if the change is intended, refresh: python scripts/make_fixtures.py (docs/RECORDINGS.md)"


@pytest.fixture(scope="module")
def pm() -> DoughPluginManager:
    return build_plugin_manager()


def test_fixtures_exist() -> None:
    assert len(FIXTURES) >= 4, f"no fixtures in {RECORDINGS}: run scripts/make_fixtures.py"
    assert sum(p.stat().st_size for p in FIXTURES) < 6e6  # a few MB in total


@pytest.mark.parametrize("path", FIXTURES, ids=[p.stem for p in FIXTURES])
def test_fixture_replays_without_divergence(path: Path, pm: DoughPluginManager) -> None:
    report = check_replay(path, pm)
    assert report.recording.complete and len(report.result.records) == len(report.recording.records)
    diff = "\n".join(str(d) for d in report.divergences)
    assert not report.divergences, f"{path.name} diverges:\n{diff}\n{REFRESH}"


def test_fixtures_cover_every_builtin_policy_and_material(pm: DoughPluginManager) -> None:
    configs = [read_recording(p).config for p in FIXTURES]
    for kind, key in (
        ("policies", "policy"),
        ("start_points", "start_point"),
        ("end_points", "end_point"),
        ("shrink", "shrink"),
    ):
        builtin = {
            e.name for e in pm.registry(kind).entries() if e.distribution == "dough-framework"
        }
        used = {c.get(key, {"name": "heuristic"})["name"] for c in configs}
        assert builtin <= used, f"no fixture uses {kind} {sorted(builtin - used)}"
    assert {c["material"]["name"] for c in configs} >= MATERIALS


def test_shrink_fixtures_do_shrink() -> None:
    for path in FIXTURES:
        rec = read_recording(path)
        shrink = rec.config["shrink"]["name"]
        push = rec.config["shrink"].get("push", shrink)  # gated pushes with a side or forward push
        actions = {r.action for r in rec.records}
        if rec.config.get("policy", {}).get("name", "heuristic") != "heuristic":
            continue  # another policy plans without the shrink group
        if shrink != "disabled":
            assert f"shrink_{push}" in actions, f"{path.name} never shrinks"
        else:
            assert actions <= {"roll", None}
