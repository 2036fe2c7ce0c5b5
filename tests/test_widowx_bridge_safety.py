"""Regression tests of issue 13 for the WidowX bridge, over a real loopback socket with
the simulated backend: hostile frames, the box along the streamed path, the client slot,
weak tokens and the fail-safe reader."""

from __future__ import annotations

import json
import random
import socket
import threading
import time
from collections.abc import Callable
from typing import Any

import pytest
from dough_framework.servers.widowx_bridge import motion, protocol
from dough_framework.servers.widowx_bridge.__main__ import main, read_token
from dough_framework.servers.widowx_bridge.backend_sim import SimBackend
from dough_framework.servers.widowx_bridge.server import BridgeServer
from widowx_helpers import ROLL, LedgerWorld, RawClient, running_bridge, stroke_message

from dough_framework.robot.arm import MotionTiming, pose_for

#: A 19.5 s stroke in real time: it is still running whatever the test does meanwhile.
SLOW = MotionTiming(approach_s=1.5, descend_s=4.5, wait_s=1.5, roll_s=7.5, lift_s=3.0, ready_s=1.5)


def wait_for(predicate: Callable[[], bool], timeout_s: float = 5.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.01)
    return True


def start_slow_stroke(bridge: BridgeServer, client: RawClient) -> int:
    """Send a slow stroke and wait until the arm moves; returns the stroke's seq."""
    seq = client.send(stroke_message(ROLL, timing=SLOW))
    assert wait_for(lambda: bridge.backend.commands > 0), "the stroke did not start"
    return seq


def frame_of(client: RawClient, seq: int, text: str) -> bytes:
    """A correctly tagged frame of a hand-written JSON body carrying ``seq``."""
    body = text.replace("SEQ", str(seq)).encode()
    return client.frame(body)


def stop_and_expect_stopped(bridge: BridgeServer, client: RawClient, stroke_seq: int) -> None:
    """``stop`` ends the running stroke: reply 'stopped', nothing rolled, nothing streamed."""
    stop_seq = client.send({"type": "stop"})
    replies = {m.get("re"): m for m in (client.read(5.0), client.read(5.0))}
    assert replies[stroke_seq]["executed"] and replies[stroke_seq]["reason"] == "stopped"
    assert replies[stop_seq]["was_moving"]
    commands = bridge.backend.commands
    time.sleep(0.15)
    assert bridge.backend.commands == commands and not bridge.backend.world.strokes


# ---------------------------------------------------------------------------- bad frames
WAYPOINT = '{"label": "ready", "pose": [1,0,0,0.2, 0,1,0,0, 0,0,1,0.1, 0,0,0,1], "duration_s": DUR}'
HUGE = "1" * 400


def stroke_text(duration: str) -> str:
    """A stroke body (``SEQ`` to fill in) whose one waypoint lasts ``duration``."""
    waypoint = WAYPOINT.replace("DUR", duration)
    return (
        '{"v": 1, "seq": SEQ, "type": "stroke", "execute": true, "waypoints": [' + waypoint + "]}"
    )


@pytest.mark.parametrize(
    "text",
    [
        stroke_text(HUGE),
        stroke_text("1e400"),
        stroke_text("-Infinity"),
        '{"v": 1, "type": "status", "seq": ' + HUGE + "}",
        '{"seq": SEQ, "type": "status", "v": ' + HUGE + "}",
        "[" * 30000 + "]" * 30000,
        '{"a": ' * 9000 + "1" + "}" * 9000,
    ],
    ids=[
        "huge-int-duration",
        "1e400",
        "-Infinity",
        "huge-seq",
        "huge-version",
        "deep-list",
        "deep-object",
    ],
)
def test_a_hostile_frame_mid_stroke_is_malformed_and_stop_still_stops(text: str) -> None:
    with running_bridge(time_scale=1.0) as bridge:
        client = RawClient(bridge.address)
        client.hello()
        stroke_seq = start_slow_stroke(bridge, client)
        client.send_raw(frame_of(client, client.seq + 1, text))
        error = client.read()
        assert error["type"] == "error" and error["code"] == "malformed", error
        assert error["re"] is None  # unreadable: it consumed no sequence number
        stop_and_expect_stopped(bridge, client, stroke_seq)


def test_deep_nesting_as_the_first_frame_locks_nobody_out() -> None:
    with running_bridge() as bridge:
        attacker = RawClient(bridge.address)
        attacker.send_raw(attacker.frame(b"[" * 30000 + b"]" * 30000))
        assert attacker.read()["code"] == "malformed"
        client = RawClient(bridge.address)
        assert client.hello()["ok"]
        client.send({"type": "status"})
        assert client.read()["type"] == "status"


def test_a_silent_client_still_stops_the_stroke_after_a_hostile_frame() -> None:
    with running_bridge(time_scale=1.0) as bridge:
        client = RawClient(bridge.address)
        client.hello()
        start_slow_stroke(bridge, client)
        client.send_raw(frame_of(client, client.seq + 1, stroke_text(HUGE)))
        started = time.monotonic()  # then silence: the link timeout (2 s) must stop it
        assert wait_for(lambda: any("no message" in s for s in bridge.stops), 10.0)
        assert time.monotonic() - started < 8.0
        assert not bridge.backend.world.strokes


def test_nesting_depth_ignores_brackets_inside_strings() -> None:
    assert protocol.nesting_depth(b'{"a": [1, {"b": "[[[[{{{{"}]}') == 3
    assert protocol.nesting_depth(b'{"a": "\\"[[[["}') == 1
    assert protocol.nesting_depth(b"[" * 100) == 100  # unterminated: counted
    assert protocol.nesting_depth(b'["a", "[[[[') == 1  # the parser reads a string to its end
    assert protocol.nesting_depth(b"1") == 0


def _depth(value: object) -> int:
    if isinstance(value, list):
        return 1 + max((_depth(v) for v in value), default=0)
    if isinstance(value, dict):
        return 1 + max((_depth(v) for v in value.values()), default=0)
    return 0


def test_nesting_depth_agrees_with_the_parsed_document() -> None:
    rng = random.Random(13)

    def document(level: int = 0) -> object:
        roll = rng.random()
        if level > 8 or roll < 0.3:
            return rng.choice(['a["]{', '\\"[', 1, None, "}}", "\u005b"])
        if roll < 0.65:
            return [document(level + 1) for _ in range(rng.randint(0, 3))]
        return {f"{rng.random()}[": document(level + 1) for _ in range(rng.randint(0, 3))}

    for _ in range(2000):
        value = document()
        assert protocol.nesting_depth(json.dumps(value).encode()) == _depth(value)


@pytest.mark.parametrize(
    "body", [b'"' + b'\\"' * 30000, b'"\\' * 30000, b'["' * 30000, b'"a' * 32000]
)
def test_nesting_depth_takes_linear_time_on_quote_storms(body: bytes) -> None:
    started = time.perf_counter()
    protocol.nesting_depth(body)
    assert time.perf_counter() - started < 0.5  # a quadratic scan took 40 s on 64 KiB


def test_numbers_are_parsed_with_bounds() -> None:
    for body in (b'{"x": %s}' % HUGE.encode(), b'{"x": 1e400}', b'{"x": NaN}', b'{"x": -Infinity}'):
        with pytest.raises(protocol.ProtocolError) as info:
            protocol.parse_body(body)
        assert info.value.code == "malformed" and not info.value.fatal
    assert protocol.parse_body(b'{"x": 123456789012345, "y": -1.5e300}') == {
        "x": 123456789012345,
        "y": -1.5e300,
    }


def test_the_reply_reporting_every_waypoint_fits_in_a_frame() -> None:
    far = -1.2345678901234567e300
    pose = [1.0, 0, 0, far, 0, 1.0, 0, far, 0, 0, 1.0, far, 0, 0, 0, 1.0]
    waypoint = {"label": "L" * 32, "pose": pose, "duration_s": 1.0}
    message = {"type": "stroke", "execute": True, "waypoints": [waypoint] * protocol.MAX_WAYPOINTS}
    with running_bridge() as bridge:
        client = RawClient(bridge.address)
        client.hello()
        client.send(message)
        reply = client.read()
        assert reply["type"] == "stroke" and not reply["ok"] and len(reply["ik"]) == 128
        assert "and 125 more" in reply["reason"]
        client.send({**message, "waypoints": [waypoint] * (protocol.MAX_WAYPOINTS + 1)})
        assert client.read()["code"] == "malformed"
        assert bridge.backend.commands == 0


# ---------------------------------------------------------------------------- fail-safe
class FailingStatusBackend(SimBackend):
    """A driver whose joint readout breaks once the arm moves (an unexpected exception
    inside the reader thread)."""

    def joints(self) -> list[float]:
        if self.commands > 0:
            raise RuntimeError("joint readout failed")
        return super().joints()


def test_an_exception_in_the_reader_ends_the_session_and_stops_the_arm() -> None:
    backend = FailingStatusBackend(LedgerWorld(), time_scale=1.0)
    bridge = BridgeServer(backend, port=0, heartbeat_s=0.1, link_timeout_s=2.0).start()
    try:
        client = RawClient(bridge.address)
        client.hello()
        start_slow_stroke(bridge, client)
        client.send({"type": "status"})
        assert client.read()["code"] == "internal"
        assert client.closed_by_peer()
        assert wait_for(lambda: any("internal error: RuntimeError" in s for s in bridge.stops))
        commands = backend.commands
        time.sleep(0.15)
        assert backend.commands == commands and not backend.world.strokes
        fresh = RawClient(bridge.address)
        assert fresh.hello()["ok"]  # the slot was freed
    finally:
        bridge.close()


def test_the_watchdog_stops_streaming_when_the_reader_is_gone() -> None:
    backend = SimBackend(LedgerWorld(), time_scale=1.0)
    waypoints = stroke_message(ROLL, timing=SLOW)["waypoints"]
    ok, _, plan = motion.solve(backend, waypoints, motion.DEFAULT_BOX, 0.05)
    assert ok
    reader = threading.Thread(target=time.sleep, args=(0.2,))  # a reader that ends
    reader.start()
    started = time.monotonic()
    why = motion.run(backend, plan, threading.Event(), reader.is_alive)
    assert "watchdog" in why and time.monotonic() - started < 1.0
    assert 0 < backend.commands < plan.count() and backend.holds == 1


# ---------------------------------------------------------------------------- the box
def _issue_waypoints() -> list[dict[str, Any]]:
    """Two in-box waypoints whose joint-space path leaves the box (issue 13)."""
    ends = [(0.367, -0.193, 0.059, 2.975), (0.366, -0.259, 0.099, 0.983)]
    return [
        {"label": label, "pose": [float(v) for v in pose_for(*end).ravel()], "duration_s": 10.0}
        for label, end in zip(("first", "second"), ends, strict=True)
    ]


def test_the_box_is_checked_at_every_streamed_set_point() -> None:
    with running_bridge() as bridge:
        client = RawClient(bridge.address)
        client.hello()
        client.send({"type": "stroke", "execute": True, "waypoints": _issue_waypoints()})
        reply = client.read()
        assert not reply["ok"] and not reply["executed"]
        first, second = reply["ik"]
        assert first["ok"] and not second["ok"] and second["joints"] is not None
        assert "path from first leaves the box at 181 of 200 set-points" in second["reason"]
        assert "second: the joint-space path" in reply["reason"]
        assert bridge.backend.commands == 0


class SetPointLog(SimBackend):
    """The simulated arm, keeping every set-point it was commanded."""

    def __init__(self) -> None:
        super().__init__(LedgerWorld())
        self.setpoints: list[list[float]] = []

    def command(self, joints: list[float], dt: float) -> bool:
        self.setpoints.append(list(joints))
        return super().command(joints, dt)


def test_every_set_point_of_an_accepted_stroke_is_inside_the_box() -> None:
    backend = SetPointLog()
    bridge = BridgeServer(backend, port=0, heartbeat_s=0.1, link_timeout_s=2.0).start()
    try:
        client = RawClient(bridge.address)
        client.hello()
        client.send(stroke_message(ROLL))
        assert client.read()["completed"]
        assert len(backend.setpoints) > 100
        box = motion.DEFAULT_BOX
        assert all(not box.outside(backend.arm.fk(q)[:3, 3]) for q in backend.setpoints)
    finally:
        bridge.close()


def test_the_bridge_forward_kinematics_matches_the_arm_model() -> None:
    backend = SimBackend(LedgerWorld())
    for q in ([0.0] * 6, [0.3, -1.0, 0.9, 0.2, 1.7, -2.0], [2.5, -1.1, -2.1, 0.0, -1.5, 1.5]):
        assert backend.fk(q) == pytest.approx(list(backend.arm.fk(q)[:3, 3]), abs=1e-12)


# ---------------------------------------------------------------------------- the slot
def test_an_idle_connection_is_closed_at_the_hello_deadline() -> None:
    with running_bridge(hello_timeout_s=0.5) as bridge:
        idle = RawClient(bridge.address)
        started = time.monotonic()
        assert idle.read(3.0)["code"] == "hello_timeout"
        assert idle.closed_by_peer() and time.monotonic() - started < 2.0
        chatty = RawClient(bridge.address)  # valid messages, but never hello
        deadline = time.monotonic() + 3.0
        codes = set()
        with pytest.raises((ConnectionError, OSError)):
            while time.monotonic() < deadline:
                chatty.send({"type": "status"})
                codes.add(chatty.read(0.5)["code"])
                time.sleep(0.1)
        assert codes <= {"hello_first", "hello_timeout"} and "hello_timeout" in codes


def test_unauthenticated_connections_never_keep_a_client_out() -> None:
    with running_bridge(hello_timeout_s=0.5) as bridge:
        stop = threading.Event()

        def squat() -> None:  # an idle connection, renewed every 0.45 s
            while not stop.is_set():
                with socket.create_connection(bridge.address, timeout=1.0):
                    stop.wait(0.45)

        squatter = threading.Thread(target=squat, daemon=True)
        squatter.start()
        try:
            for _ in range(5):
                client = RawClient(bridge.address)
                assert client.hello()["ok"]
                client.send({"type": "bye"})
                assert client.closed_by_peer()
                time.sleep(0.1)
        finally:
            stop.set()
            squatter.join()


def test_more_pending_connections_than_allowed_evict_the_oldest() -> None:
    with running_bridge(max_pending=2) as bridge:
        oldest = RawClient(bridge.address)
        others = [RawClient(bridge.address) for _ in range(2)]
        assert oldest.closed_by_peer(2.0)
        client = others[-1]
        assert client.hello()["ok"]


def test_reconnecting_right_after_bye_is_never_busy() -> None:
    with running_bridge() as bridge:
        for _ in range(10):
            client = RawClient(bridge.address)
            client.hello()
            client.send({"type": "bye"})
            client.close()  # and straight back, without waiting for the bridge to hang up
            again = RawClient(bridge.address)
            assert again.hello()["ok"]
            again.send({"type": "bye"})
            assert again.closed_by_peer()


def test_a_second_client_is_refused_busy_while_one_is_connected() -> None:
    with running_bridge() as bridge:
        first = RawClient(bridge.address)
        first.hello()
        second = RawClient(bridge.address)
        second.send({"type": "hello", "nonce": protocol.new_nonce()})
        assert second.read()["code"] == "busy" and second.closed_by_peer()
        first.send({"type": "status"})
        assert first.read()["type"] == "status"


# ---------------------------------------------------------------------------- tokens
@pytest.mark.parametrize("token", [" " * 20, "\t\n  \r\n"])
def test_a_whitespace_token_is_refused_off_loopback(token: str) -> None:
    with pytest.raises(ValueError, match="without a token"):
        protocol.check_bind("0.0.0.0", token)


def test_a_token_needs_16_characters_that_are_not_whitespace() -> None:
    with pytest.raises(ValueError, match="has 15 characters that are not whitespace"):
        protocol.check_bind("0.0.0.0", " a b c d e f g h i j k l m n o ")
    protocol.check_bind("0.0.0.0", "  0123456789abcdef \n")


def test_the_token_is_stripped_on_both_sides(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(protocol.TOKEN_ENV, "  0123456789abcdef\n")
    assert read_token(None) == "0123456789abcdef"
    assert protocol.key_bytes("0123456789abcdef\n") == protocol.key_bytes("0123456789abcdef")
    monkeypatch.setenv(protocol.TOKEN_ENV, " \t ")
    assert read_token(None) is None


def test_the_bridge_refuses_to_start_with_a_whitespace_token(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setenv(protocol.TOKEN_ENV, " " * 32)
    assert main(["--backend", "sim", "--host", "0.0.0.0", "--port", "0"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("widowx_bridge: error: refusing to bind '0.0.0.0' without a token")
    assert "\n" not in err


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--link-timeout-s", "inf"], "link_timeout_s = inf must be a positive, finite number"),
        (["--link-timeout-s", "30"], "link_timeout_s = 30 s is above 10 s: a lost link must stop"),
        (["--heartbeat-s", "nan"], "heartbeat_s = nan must be a positive, finite number"),
        (["--period-s", "0"], "period_s = 0.0 must be a positive, finite number"),
        (["--box", "nan", "1", "0", "1", "0", "1"], "a box needs 3 finite minima and 3 finite"),
        (["--port", "70000"], "port 70000 is not a TCP port (0-65535"),
        (["--time-scale", "-1"], "--time-scale -1.0 must be a finite number >= 0"),
    ],
)
def test_settings_that_would_weaken_the_fail_safe_stop_the_bridge_in_one_line(
    args: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    """An infinite link timeout would never stop the arm on a lost link; a NaN box edge
    would hide the box; a port out of range was a traceback."""
    port = [] if "--port" in args else ["--port", "0"]
    assert main(["--backend", "sim", *port, *args]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("widowx_bridge: error: ") and message in err, err
    assert "\n" not in err
