"""Fuzzing the WidowX bridge over loopback: a few thousand seeded hostile frames; after
each one the bridge answers a probe or hangs up, and after every batch of them a fresh
client is answered and a stop stops its stroke (tests/bridge_fuzz.py)."""

from __future__ import annotations

import bridge_fuzz
from widowx_helpers import running_bridge

CASES = 3000


def test_the_bridge_survives_hostile_frames_and_still_stops() -> None:
    with running_bridge(time_scale=bridge_fuzz.TIME_SCALE, hello_timeout_s=1.0) as bridge:
        tally = bridge_fuzz.run(bridge, CASES, seed=13)
    assert tally.cases == CASES and tally.batches == CASES // 100
    assert tally.replies["malformed"] > CASES // 2  # most frames reach the message checks
    assert tally.replies["stroke"] > 0  # some got through to a checked stroke
    assert tally.closed_by_bridge > 0 and tally.replies["auth"] > 0  # fatal ones close
    assert not any("internal error" in s for s in bridge.stops)
