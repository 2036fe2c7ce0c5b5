"""Shared pieces of the WidowX bridge tests: a bridge in a thread and a raw client that
can send anything, well-formed or not."""

from __future__ import annotations

import json
import math
import socket
import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from dough_framework.servers.widowx_bridge import protocol
from dough_framework.servers.widowx_bridge.backend_sim import SimBackend
from dough_framework.servers.widowx_bridge.server import BridgeServer

from dough_framework.robot.arm import MotionTiming, WidowX250s, plan_stroke
from dough_framework.types import RollResult, Stroke

HEARTBEAT_S = 0.1
LINK_TIMEOUT_S = 2.0


class LedgerWorld:
    """A stand-in rig that records the strokes it is asked to roll (the bridge tests
    check what reaches the world, not the dough physics)."""

    def __init__(self) -> None:
        self.strokes: list[Stroke] = []
        self.t = 0.0

    def now(self) -> float:
        return self.t

    def execute(self, stroke: Stroke) -> RollResult:
        self.strokes.append(stroke)
        self.t += 6.93
        return RollResult(ok=True, duration_s=6.93, press_force_n=4.2, pin_bottom_z=0.004)


@contextmanager
def running_bridge(
    world: Any | None = None, time_scale: float = 0.0, **kw: Any
) -> Iterator[BridgeServer]:
    backend = SimBackend(world if world is not None else LedgerWorld(), time_scale=time_scale)
    kw.setdefault("heartbeat_s", HEARTBEAT_S)
    kw.setdefault("link_timeout_s", LINK_TIMEOUT_S)
    server = BridgeServer(backend, port=0, **kw).start()
    try:
        yield server
    finally:
        server.close()


class RawClient:
    """A bare protocol client: frames are built by hand, replies read with a timeout."""

    def __init__(self, address: tuple[str, int], token: str | None = None) -> None:
        self.sock = socket.create_connection(address, timeout=2.0)
        self.key = protocol.key_bytes(token)
        self.decoder = protocol.Decoder(self.key)
        self.session = b""
        self.seq = 0

    def send_raw(self, data: bytes) -> None:
        self.sock.sendall(data)

    def frame(self, body: bytes) -> bytes:
        return protocol.HEADER.pack(len(body)) + protocol.tag(self.key, self.session, body) + body

    def send(self, message: dict[str, Any], seq: int | None = None) -> int:
        if seq is None:
            self.seq += 1
            seq = self.seq
        body = json.dumps({"v": protocol.VERSION, "seq": seq, **message}).encode()
        self.send_raw(self.frame(body))
        return seq

    def read(self, timeout_s: float = 2.0, skip_heartbeats: bool = True) -> dict[str, Any]:
        deadline = time.monotonic() + timeout_s
        while True:
            message = self.decoder.next()
            if message is not None:
                if skip_heartbeats and message.get("type") == "heartbeat":
                    continue
                return message
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError("no message from the bridge")
            self.sock.settimeout(left)
            data = self.sock.recv(65536)
            if not data:
                raise ConnectionError("the bridge closed the connection")
            self.decoder.feed(data)

    def hello(self) -> dict[str, Any]:
        self.send({"type": "hello", "nonce": protocol.new_nonce()})
        reply = self.read()
        assert reply["type"] == "hello", reply
        self.session = self.decoder.session = reply["session"].encode()
        return reply

    def closed_by_peer(self, timeout_s: float = 3.0) -> bool:
        try:
            while True:
                self.read(timeout_s)
        except ConnectionError:
            return True
        except (TimeoutError, OSError):
            return False

    def close(self) -> None:
        self.sock.close()


def stroke_message(
    stroke: Stroke, execute: bool = True, timing: MotionTiming | None = None
) -> dict[str, Any]:
    """A stroke request as the widowx actuator builds it."""
    motion = plan_stroke(WidowX250s(), stroke, timing or MotionTiming())
    return {
        "type": "stroke",
        "execute": execute,
        "waypoints": [
            {"label": w.label, "pose": [float(v) for v in w.pose.ravel()], "duration_s": float(d)}
            for w, d in zip(motion.waypoints, motion.durations_s, strict=True)
        ],
        "stroke": {
            "kind": stroke.kind,
            "start": list(stroke.start),
            "end": list(stroke.end),
            "yaw": stroke.yaw,
            "pin_along_motion": stroke.pin_along_motion,
        },
    }


ROLL = Stroke(
    kind="roll", start=(0.17, 0.0, 0.055), end=(0.22, 0.02, 0.055), yaw=math.atan2(0.02, 0.05)
)
