"""The WidowX bridge over a real loopback socket: protocol checks, bind policy, stops.

The bridge runs the simulated backend in a thread; a raw client sends hand-made frames.
"""

from __future__ import annotations

import json
import time

import pytest
from dough_framework.servers.widowx_bridge import protocol
from dough_framework.servers.widowx_bridge.motion import Box
from dough_framework.servers.widowx_bridge.server import BridgeServer
from widowx_helpers import ROLL, RawClient, running_bridge, stroke_message

from dough_framework.robot.arm import MotionTiming
from dough_framework.types import Stroke

TOKEN = "0123456789abcdef0123456789abcdef"


def test_hello_status_and_a_stroke_with_ik_per_pose() -> None:
    with running_bridge() as bridge:
        client = RawClient(bridge.address)
        hello = client.hello()
        assert hello["clock"] == "simulated" and hello["robot"] == "wx250s"
        client.send({"type": "status"})
        status = client.read()
        assert status["ok"] and not status["busy"] and len(status["joints"]) == 6
        request = stroke_message(ROLL)
        client.send(request)
        reply = client.read()
        assert reply["ok"] and reply["executed"] and reply["completed"]
        assert [r["label"] for r in reply["ik"]] == [w["label"] for w in request["waypoints"]]
        assert all(r["ok"] and len(r["joints"]) == 6 for r in reply["ik"])
        assert reply["press_force_n"] == pytest.approx(4.2)
        world = bridge.backend.world
        assert len(world.strokes) == 1
        assert world.strokes[0].start == pytest.approx(ROLL.start)
        assert world.strokes[0].end == pytest.approx(ROLL.end)
        assert reply["time_s"] == pytest.approx(6.93)
        client.close()


def test_a_check_only_stroke_never_moves() -> None:
    with running_bridge() as bridge:
        client = RawClient(bridge.address)
        client.hello()
        client.send(stroke_message(ROLL, execute=False))
        reply = client.read()
        assert reply["ok"] and not reply["executed"] and len(reply["ik"]) > 5
        assert bridge.backend.commands == 0 and not bridge.backend.world.strokes


def test_an_unreachable_pose_is_reported_per_pose_and_nothing_moves() -> None:
    request = stroke_message(ROLL)
    far = json.loads(json.dumps(request))
    last_roll = max(k for k, w in enumerate(far["waypoints"]) if w["label"] == "roll")
    far["waypoints"][last_roll]["pose"][3] = 0.80  # x: beyond the arm's reach
    with running_bridge(box=_wide_box()) as bridge:
        client = RawClient(bridge.address)
        client.hello()
        client.send(far)
        reply = client.read()
        assert not reply["ok"] and not reply["executed"]
        failed = [r for r in reply["ik"] if not r["ok"]]
        assert [r["label"] for r in failed] == ["roll"]
        assert failed[0]["joints"] is None and "reaches" in failed[0]["reason"]
        assert reply["ik"][last_roll + 1]["ok"]  # later poses are still checked
        assert bridge.backend.commands == 0 and not bridge.backend.world.strokes
        client.send(request)  # the session goes on
        assert client.read()["ok"]


def _wide_box() -> Box:
    return Box((-1.0, -1.0, -1.0), (1.0, 1.0, 1.0))


def test_the_bridge_box_refuses_before_ik() -> None:
    low = Stroke(kind="roll", start=(0.17, 0.0, 0.01), end=(0.2, 0.0, 0.01), yaw=0.0)
    with running_bridge() as bridge:
        client = RawClient(bridge.address)
        client.hello()
        client.send(stroke_message(low))
        reply = client.read()
        assert not reply["ok"] and "outside the bridge's box" in reply["reason"]
        assert bridge.backend.commands == 0


def test_out_of_order_and_duplicate_messages_are_rejected_without_moving() -> None:
    with running_bridge() as bridge:
        client = RawClient(bridge.address)
        client.hello()  # seq 1
        client.send(stroke_message(ROLL), seq=3)  # skips 2
        assert client.read()["code"] == "sequence"
        client.send(stroke_message(ROLL), seq=1)  # a replay of the hello's number
        error = client.read()
        assert error["code"] == "sequence" and "duplicate" in error["message"]
        assert bridge.backend.commands == 0 and not bridge.backend.world.strokes
        client.seq = 1
        client.send({"type": "status"})  # seq 2 is still the expected one
        assert client.read()["type"] == "status"


def test_messages_before_hello_are_rejected() -> None:
    with running_bridge() as bridge:
        client = RawClient(bridge.address)
        client.send(stroke_message(ROLL))
        assert client.read()["code"] == "hello_first"
        assert bridge.backend.commands == 0


@pytest.mark.parametrize(
    "body",
    [
        b"{not json",
        b"[1, 2, 3]",
        b"\xff\xfe",
        b'{"v": 1, "seq": 2, "type": "stroke", "execute": true, "waypoints": '
        b'[{"label": "a", "pose": [NaN, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1], '
        b'"duration_s": 1}]}',
    ],
)
def test_malformed_bodies_are_rejected_and_the_session_goes_on(body: bytes) -> None:
    with running_bridge() as bridge:
        client = RawClient(bridge.address)
        client.hello()
        client.send_raw(client.frame(body))
        assert client.read()["code"] == "malformed"
        assert bridge.backend.commands == 0
        client.seq = 1  # an unreadable body consumes no sequence number
        client.send({"type": "status"})
        assert client.read()["type"] == "status"


def _waypoint(**over: object) -> dict[str, object]:
    pose = [1.0, 0, 0, 0.2, 0, 1.0, 0, 0.0, 0, 0, 1.0, 0.1, 0, 0, 0, 1.0]
    return {"label": "ready", "pose": pose, "duration_s": 1.0, **over}


@pytest.mark.parametrize(
    "message",
    [
        {"type": "launch"},
        {"type": "stroke", "execute": "yes", "waypoints": [_waypoint()]},
        {"type": "stroke", "execute": True, "waypoints": []},
        {"type": "stroke", "execute": True, "waypoints": [_waypoint(pose=[0.0] * 15)]},
        {"type": "stroke", "execute": True, "waypoints": [_waypoint(pose=[2.0] * 16)]},
        {"type": "stroke", "execute": True, "waypoints": [_waypoint(duration_s=-1)]},
        {"type": "stroke", "execute": True, "waypoints": [_waypoint(duration_s=1e6)]},
        {"type": "stroke", "execute": True, "waypoints": [_waypoint(label=7)]},
        {"type": "stroke", "execute": True, "waypoints": [_waypoint()], "stroke": {"kind": 1}},
    ],
)
def test_malformed_messages_are_rejected_without_moving(message: dict[str, object]) -> None:
    with running_bridge() as bridge:
        client = RawClient(bridge.address)
        client.hello()
        client.send(message)
        reply = client.read()
        assert reply["type"] == "error" and reply["code"] == "malformed", reply
        assert bridge.backend.commands == 0


def test_an_oversized_frame_closes_the_link_and_holds_the_arm() -> None:
    with running_bridge() as bridge:
        client = RawClient(bridge.address)
        client.hello()
        holds = bridge.backend.holds
        client.send_raw(protocol.HEADER.pack(protocol.MAX_BODY + 1) + b"\0" * 64)
        assert client.read()["code"] == "oversized"
        assert client.closed_by_peer()
        assert bridge.backend.commands == 0 and bridge.backend.holds > holds


def test_an_oversized_message_is_refused_when_encoding() -> None:
    with pytest.raises(protocol.ProtocolError, match="exceeds"):
        protocol.encode({"pad": "x" * protocol.MAX_BODY}, b"", b"")


def test_a_wrong_version_is_refused() -> None:
    with running_bridge() as bridge:
        client = RawClient(bridge.address)
        body = json.dumps({"v": 99, "seq": 1, "type": "hello", "nonce": "n" * 16}).encode()
        client.send_raw(client.frame(body))
        assert client.read()["code"] == "version"
        assert client.closed_by_peer()


def test_the_token_is_checked_on_every_message() -> None:
    with running_bridge(host="127.0.0.2", token=TOKEN) as bridge:
        good = RawClient(bridge.address, token=TOKEN)
        assert good.hello()["ok"]
        good.close()
        time.sleep(0.1)
        wrong = RawClient(bridge.address, token="f" * 32)
        wrong.send({"type": "hello", "nonce": protocol.new_nonce()})
        with pytest.raises(protocol.ProtocolError, match="tag"):
            wrong.read()  # the bridge's reply is tagged with the real token
        assert wrong.closed_by_peer()
        assert bridge.backend.commands == 0


def test_bind_policy() -> None:
    for host in ("127.0.0.1", "127.0.0.2", "::1", "localhost"):
        assert protocol.is_loopback(host)
        protocol.check_bind(host, None)
    for host in ("0.0.0.0", "", "::", "192.168.1.20", "robot-pc.local"):
        assert not protocol.is_loopback(host)
        with pytest.raises(ValueError, match="without a token"):
            protocol.check_bind(host, None)
    with pytest.raises(ValueError, match="at least 16"):
        protocol.check_bind("0.0.0.0", "short")
    protocol.check_bind("0.0.0.0", TOKEN)  # the policy passes; nothing is bound here


def test_the_server_refuses_a_public_bind_without_a_token_before_binding() -> None:
    from dough_framework.servers.widowx_bridge.backend_sim import SimBackend
    from widowx_helpers import LedgerWorld

    with pytest.raises(ValueError, match="without a token"):
        BridgeServer(SimBackend(LedgerWorld()), host="0.0.0.0", port=0)


def _stopped(bridge: BridgeServer, why: str) -> bool:
    """Whether the bridge logged a stop for ``why`` (the stroke's own "stopped" entry
    and the link's entry arrive from two threads, in either order)."""
    return any(why in entry for entry in bridge.stops)


def test_silence_from_the_client_stops_a_running_stroke() -> None:
    # a 19.5 s stroke in real time: far longer than the 2 s link timeout, even on a
    # loaded machine where the server's threads are slow to run
    slow = MotionTiming(
        approach_s=1.5, descend_s=4.5, wait_s=1.5, roll_s=7.5, lift_s=3.0, ready_s=1.5
    )
    with running_bridge(time_scale=1.0) as bridge:
        client = RawClient(bridge.address)
        client.hello()
        client.send(stroke_message(ROLL, timing=slow))  # and then no heartbeats
        started = time.monotonic()
        while (
            not _stopped(bridge, "no message from the client") and time.monotonic() - started < 15
        ):
            time.sleep(0.02)
        assert _stopped(bridge, "no message from the client")
        assert time.monotonic() - started < 10.0  # the link timeout is 2 s
        commands = bridge.backend.commands
        time.sleep(0.2)
        assert bridge.backend.commands == commands  # nothing streamed after the stop
        assert not bridge.backend.world.strokes  # the roll never happened


def test_a_client_vanishing_mid_stroke_stops_the_arm() -> None:
    with running_bridge(time_scale=1.0) as bridge:
        client = RawClient(bridge.address)
        client.hello()
        client.send(stroke_message(ROLL))
        started = time.monotonic() + 5.0
        while bridge.backend.commands == 0 and time.monotonic() < started:
            time.sleep(0.01)  # wait until the arm moves (under load this takes a while)
        client.close()
        deadline = time.monotonic() + 4.0
        while not _stopped(bridge, "link dropped mid-stroke") and time.monotonic() < deadline:
            time.sleep(0.02)
        assert _stopped(bridge, "link dropped mid-stroke")
        assert bridge.backend.holds >= 1 and not bridge.backend.world.strokes


def test_stop_interrupts_a_stroke_and_a_second_client_is_refused() -> None:
    with running_bridge(time_scale=1.0) as bridge:
        client = RawClient(bridge.address)
        client.hello()
        seq = client.send(stroke_message(ROLL))
        other = RawClient(bridge.address)
        assert other.read()["code"] == "busy" and other.closed_by_peer()
        client.send({"type": "heartbeat"})
        client.send({"type": "stop"})
        replies = {m["re"]: m for m in (client.read(), client.read())}
        assert replies[seq]["executed"] and not replies[seq]["completed"]
        assert replies[seq]["reason"] == "stopped"
        assert replies[seq + 2]["was_moving"]
        assert not bridge.backend.world.strokes
