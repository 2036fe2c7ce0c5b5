"""The example plugins pass the framework's conformance checks and run on the sim rig."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import dough_example_plugin

from dough_framework.testing import check_plugin


def test_the_start_point_conforms(dough_pm: Callable[..., Any], tmp_path: Path) -> None:
    check_plugin(
        dough_pm(dough_example_plugin), "start_points", "jittered_highest", workdir=tmp_path
    )


def test_the_policy_conforms(dough_pm: Callable[..., Any], tmp_path: Path) -> None:
    check_plugin(dough_pm(dough_example_plugin), "policies", "turning", workdir=tmp_path)


def test_a_short_run_with_the_start_point(dough_episode: Callable[..., Any]) -> None:
    result = dough_episode(["start_point=jittered_highest", "max_rolls=2"], dough_example_plugin)
    assert result.stop_reason == "max rolls"
    assert all(r.metrics is not None and 0.0 <= r.metrics.iou <= 1.0 for r in result.records)
