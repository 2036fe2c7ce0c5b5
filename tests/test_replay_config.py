"""``dough replay`` on a structurally valid recording whose stored config (or end
message) was edited: one line naming what is wrong, exit 2, never 1 ("diverged")."""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from record_samples import rewrite

from dough_framework import cli
from dough_framework.recording.format import Topic

FIXTURE = (
    Path(__file__).resolve().parents[1] / "recordings/play_doh_highest_point_target_disabled.mcap"
)


def _edit(
    topic: str, change: Callable[[dict[str, Any]], Any]
) -> Callable[[str, int, bytes], bytes]:
    def edit(t: str, n: int, data: bytes) -> bytes:
        if t != topic or n != 0:
            return data
        value = json.loads(data)
        change(value)
        return json.dumps(value).encode()

    return edit


def _config(change: Callable[[dict[str, Any]], Any]) -> tuple[str, Callable[..., Any]]:
    return Topic.RUN, lambda run: change(run["config"])


CASES: dict[str, tuple[tuple[str, Callable[..., Any]], str]] = {
    "unknown key": (_config(lambda c: c.update(t_maxx=3)), "t_maxx: Key 't_maxx' not in"),
    "unknown nested key": (
        _config(lambda c: c["perception"].update(seg_foo=1)),
        "perception.seg_foo: Key 'seg_foo' not in",
    ),
    "unknown plugin param": (
        _config(lambda c: c["start_point"].update(kk=1)),
        "start_point.kk: Key 'kk' not in 'HighestPointParams'",
    ),
    "wrong type": (_config(lambda c: c.update(t_max="soon")), "t_max: Value 'soon'"),
    "wrong nested type": (
        _config(lambda c: c["press"].update(gain=[1, 2])),
        "press.gain: Value '[1, 2]'",
    ),
    "missing seed": (_config(lambda c: c.pop("seed")), "stored config has no 'seed'"),
    "seed not a number": (_config(lambda c: c.update(seed="x")), "seed: Value 'x'"),
    "number out of range": (
        _config(lambda c: c.update(iou_min=math.nan)),
        "iou_min = nan is not allowed",
    ),
    "material rule": (
        _config(lambda c: c["material"].update(bow_wave=2.0)),
        "bow_wave = 2.0 must be in [0, 1)",
    ),
    "section not a mapping": (_config(lambda c: c.update(press=3)), "PressParams"),
    "config not a mapping": ((Topic.RUN, lambda run: run.update(config=[1])), "/dough/run"),
    "empty end": ((Topic.END, lambda end: end.clear()), "KeyError: 'stop_reason'"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_an_edited_config_is_one_line_and_exit_2(
    case: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (topic, change), message = CASES[case]
    bad = tmp_path / "edited.mcap"
    rewrite(FIXTURE, bad, edit=_edit(topic, change))
    code = cli.main(["replay", str(bad), "--check"])
    out, err = capsys.readouterr()
    lines = [line for line in err.splitlines() if not line.startswith("warning:")]
    assert code == 2, out + err  # 1 would say "diverged"
    assert lines == [lines[0]] and str(bad) in lines[0] and message in lines[0], lines
    assert out == ""


def test_the_unedited_fixture_replays_without_divergence(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert cli.main(["replay", str(FIXTURE), "--check"]) == 0
    assert "no divergence" in capsys.readouterr().out
