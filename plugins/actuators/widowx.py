"""Actuator ``widowx``: the real WidowX-250s through the bridge (servers/widowx_bridge).

Every stroke is planned here with the arm model of ``dough_framework.robot.arm`` (approach,
touch, wait, Cartesian roll, lift, ready; the motion times of ``timing``), every pose is
checked against the run's ``workspace`` box, and only then sent; the bridge checks the
IK of every pose again on the robot and answers per pose before anything moves.
A dropped link, a missing heartbeat or a timeout raises :class:`HardwareError`; the
bridge stops the arm whenever the link drops, and ``close`` stops it too.

First runs: ``actuator.dry_run=true`` (nothing moves; the bridge only checks IK) or
``actuator.raise_z=0.05`` (every stroke 5 cm higher: the pin rolls in the air).
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import os
import socket
import threading
import time
from dataclasses import dataclass, field
from typing import Any

from dough_framework.servers.widowx_bridge import protocol

from dough_framework import __version__, hookimpl
from dough_framework.context import RunContext
from dough_framework.errors import ConfigError, HardwareError
from dough_framework.hardware.clock import monotonic_clock
from dough_framework.registry import Params
from dough_framework.robot.arm import (
    MotionTiming,
    StrokeMotion,
    Unreachable,
    WidowX250s,
    plan_stroke,
)
from dough_framework.robot.arm import ready_pose as timing_ready_pose
from dough_framework.types import FloatArray, RollResult, Stroke
from dough_framework.validation import bounded

START_HINT = "start the bridge: cd servers && python3 -m widowx_bridge (docs/HARDWARE.md)"


class BridgeLink:
    """One connection to the bridge: hello, requests and replies, heartbeats both ways.

    Replies are matched to requests by ``re``; any protocol violation, silence longer
    than the bridge's ``link_timeout_s`` or a closed socket fails the link, and every
    later call raises :class:`HardwareError`.
    """

    def __init__(self, host: str, port: int, token: str | None, timeout_s: float) -> None:
        self.where = f"{host}:{port}"
        try:
            self._sock = socket.create_connection((host, port), timeout=timeout_s)
        except OSError as exc:
            reason = exc.strerror or type(exc).__name__
            raise HardwareError(
                f"widowx bridge not reachable at {self.where} ({reason}); {START_HINT}"
            ) from None
        self._decoder = protocol.Decoder(protocol.key_bytes(token))
        self._incoming = protocol.SequenceCheck()
        self._counter = protocol.Counter()
        self._session = b""
        self._send_lock = threading.Lock()
        self._cond = threading.Condition()
        self._replies: dict[int, protocol.Message] = {}
        self._error: str | None = None
        self._closed = threading.Event()
        self.arm_time = 0.0
        self.hello = self._handshake(timeout_s)
        self.heartbeat_s = float(self.hello["heartbeat_s"])
        self.link_timeout_s = float(self.hello["link_timeout_s"])
        self._last_rx = time.monotonic()
        self._sock.settimeout(self.link_timeout_s)
        self._threads = [
            threading.Thread(target=self._read_loop, name="widowx-reader", daemon=True),
            threading.Thread(target=self._heartbeat_loop, name="widowx-heartbeat", daemon=True),
        ]
        for thread in self._threads:
            thread.start()

    # ------------------------------------------------------------------ handshake
    def _handshake(self, timeout_s: float) -> protocol.Message:
        nonce = protocol.new_nonce()
        self._send({"type": "hello", "nonce": nonce, "client": f"dough_framework {__version__}"})
        deadline = time.monotonic() + timeout_s
        while True:
            message = self._next_message(deadline)
            if message.get("type") == "error":
                self._sock.close()
                raise HardwareError(
                    f"widowx bridge at {self.where} refused the connection: "
                    f"{message.get('message')}"
                )
            if message.get("type") == "hello" and message.get("nonce") == nonce:
                self._session = self._decoder.session = str(message["session"]).encode("ascii")
                self._note(message)
                return message

    def _next_message(self, deadline: float) -> protocol.Message:
        while True:
            try:
                message = self._decoder.next()
            except protocol.ProtocolError as exc:
                self._sock.close()
                raise HardwareError(self._explain(exc)) from None
            if message is not None:
                self._incoming.check(message)
                return message
            left = deadline - time.monotonic()
            if left <= 0:
                self._sock.close()
                raise HardwareError(f"widowx bridge at {self.where} did not answer hello")
            self._sock.settimeout(left)
            try:
                data = self._sock.recv(65536)
            except OSError as exc:
                self._sock.close()
                raise HardwareError(
                    f"widowx bridge at {self.where} did not answer hello ({exc}); {START_HINT}"
                ) from None
            if not data:
                self._sock.close()
                raise HardwareError(f"widowx bridge at {self.where} closed the connection")
            self._decoder.feed(data)

    def _explain(self, exc: protocol.ProtocolError) -> str:
        if exc.code == "auth":
            return (
                f"widowx bridge at {self.where}: message tags do not match: the token "
                f"differs from the bridge's (set {protocol.TOKEN_ENV} or actuator.token_file)"
            )
        return f"widowx bridge at {self.where} sent a bad message ({exc.code}: {exc})"

    # ------------------------------------------------------------------ sending
    def _send(self, message: dict[str, Any]) -> int:
        with self._send_lock:
            seq = self._counter.next()
            message.update(v=protocol.VERSION, seq=seq)
            try:
                self._sock.sendall(protocol.encode(message, self._decoder.key, self._session))
            except OSError as exc:
                self._fail(f"send failed ({exc})")
        return seq

    def request(self, message: dict[str, Any], timeout_s: float) -> protocol.Message:
        """Send ``message`` and wait for its reply (raises on errors and timeouts)."""
        self.check()
        seq = self._send(message)
        deadline = time.monotonic() + timeout_s
        with self._cond:
            while seq not in self._replies:
                self.check()
                left = deadline - time.monotonic()
                if left <= 0:
                    raise HardwareError(
                        f"widowx bridge at {self.where}: no reply to {message['type']} within "
                        f"{timeout_s:.1f} s"
                    )
                self._cond.wait(left)
            reply = self._replies.pop(seq)
        if reply.get("type") == "error":
            raise HardwareError(
                f"widowx bridge at {self.where} rejected {message['type']}: "
                f"{reply.get('code')}: {reply.get('message')}"
            )
        return reply

    def check(self) -> None:
        """Raise when the link has failed."""
        if self._error is not None:
            raise HardwareError(self._error)

    # ------------------------------------------------------------------ threads
    def _note(self, message: protocol.Message) -> None:
        time_s = message.get("time_s")
        if isinstance(time_s, (int, float)) and math.isfinite(time_s):
            self.arm_time = float(time_s)

    def _read_loop(self) -> None:
        while not self._closed.is_set():
            try:
                data = self._sock.recv(65536)
            except TimeoutError:
                continue
            except OSError as exc:
                self._fail(f"link lost ({exc})")
                return
            if not data:
                self._fail("the bridge closed the connection")
                return
            self._decoder.feed(data)
            try:
                while (message := self._decoder.next()) is not None:
                    self._incoming.check(message)
                    self._last_rx = time.monotonic()
                    self._dispatch(message)
            except protocol.ProtocolError as exc:
                self._fail(self._explain(exc), prefix=False)
                return

    def _dispatch(self, message: protocol.Message) -> None:
        self._note(message)
        re = message.get("re")
        if isinstance(re, int):
            with self._cond:
                self._replies[re] = message
                self._cond.notify_all()
        elif message.get("type") == "error":
            self._fail(f"the bridge reported {message.get('code')}: {message.get('message')}")

    def _heartbeat_loop(self) -> None:
        while not self._closed.wait(self.heartbeat_s):
            quiet = time.monotonic() - self._last_rx
            if quiet > self.link_timeout_s:
                self._fail(f"no heartbeat from the bridge for {quiet:.1f} s")
                return
            self._send({"type": "heartbeat"})

    def _fail(self, reason: str, prefix: bool = True) -> None:
        with self._cond:
            if self._error is None and not self._closed.is_set():
                self._error = (
                    f"widowx bridge at {self.where}: {reason}; the bridge stops the arm when "
                    "the link drops: check the arm and the bridge before a new run"
                    if prefix
                    else reason
                )
            self._cond.notify_all()
        self._closed.set()
        with contextlib.suppress(OSError):
            self._sock.close()

    def close(self) -> None:
        """Stop the arm (best effort), say bye, wait for the bridge to hang up, close."""
        polite = self._error is None and not self._closed.is_set()
        if polite:
            with contextlib.suppress(HardwareError):
                self.request({"type": "stop"}, timeout_s=2.0)
            self._send({"type": "bye"})
        self._closed.set()
        for thread in self._threads:  # the reader ends when the bridge closes its side
            if thread is not threading.current_thread():
                thread.join(timeout=2.0)
        with contextlib.suppress(OSError):
            self._sock.close()


@dataclass
class WidowXParams(Params):
    """Where the bridge listens, the motion times and the safe-first-run switches.

    The token comes from ``token_file`` or ``$WIDOWX_BRIDGE_TOKEN`` (never from the run
    config, which recordings keep); it is required for a bridge off loopback.
    """

    name: str = "widowx"
    host: str = "127.0.0.1"
    port: int = bounded(protocol.DEFAULT_PORT, ge=1, le=65535)
    token_file: str | None = None
    connect_timeout_s: float = bounded(5.0, gt=0.0)
    reply_margin_s: float = bounded(5.0, ge=0.0)
    ready_move_s: float = bounded(3.0, gt=0.0)
    dry_run: bool = False
    raise_z: float = bounded(0.0, ge=0.0)  # it lifts strokes, never lowers them
    timing: MotionTiming = field(default_factory=MotionTiming)


def _token(params: WidowXParams) -> str | None:
    if params.token_file:
        try:
            with open(params.token_file, encoding="utf-8") as handle:
                return handle.read().strip() or None
        except OSError as exc:
            raise ConfigError(f"widowx: cannot read token_file: {exc}") from None
    return os.environ.get(protocol.TOKEN_ENV) or None


class WidowXActuator:
    """Executes strokes on the arm behind the bridge (see the module docstring)."""

    def __init__(self, params: WidowXParams, ctx: RunContext) -> None:
        token = _token(params)
        if not protocol.is_loopback(params.host) and not token:
            raise ConfigError(
                f"widowx: the bridge at {params.host} is not on loopback: set "
                f"{protocol.TOKEN_ENV} or actuator.token_file to the bridge's token"
            )
        self.params = params
        self.box = ctx.run.workspace
        self.arm = WidowX250s()
        self.link = BridgeLink(params.host, params.port, token, params.connect_timeout_s)
        self.simulated = self.link.hello.get("clock") == "simulated"
        self._clock = monotonic_clock(ctx)
        self.last_motion: StrokeMotion | None = None  # the plan of the last stroke sent
        try:
            self._go_ready()
        except BaseException:
            self.link.close()
            raise

    def now(self) -> float:
        """Seconds on the arm's clock (the bridge's simulated clock, or monotonic)."""
        self.link.check()
        return self.link.arm_time if self.simulated else self._clock()

    def _go_ready(self) -> None:
        """Move to the ready pose (out of the camera's view) before the first capture."""
        pose = timing_ready_pose(self.params.timing)
        self._send([("ready", pose, self.params.ready_move_s)], None)

    def execute(self, stroke: Stroke) -> RollResult:
        """Plan, check and run one stroke; raises HardwareError when it cannot."""
        lift = self.params.raise_z
        raised = dataclasses.replace(
            stroke,
            start=(stroke.start[0], stroke.start[1], stroke.start[2] + lift),
            end=(stroke.end[0], stroke.end[1], stroke.end[2] + lift),
        )
        try:
            motion = plan_stroke(self.arm, raised, self.params.timing)
        except Unreachable as exc:
            raise HardwareError(f"widowx: stroke not sent, {exc}; the arm did not move") from None
        waypoints = [
            (w.label, w.pose, float(d))
            for w, d in zip(motion.waypoints, motion.durations_s, strict=True)
        ]
        reply = self._send(waypoints, raised)
        self.last_motion = motion
        if self.params.dry_run:
            return RollResult(ok=True, duration_s=0.0, reason="dry run: the arm did not move")
        return RollResult(
            ok=True,
            duration_s=float(reply.get("duration_s", motion.duration_s)),
            press_force_n=reply.get("press_force_n"),
            pin_bottom_z=reply.get("pin_bottom_z"),
        )

    def move_to(self, pose: FloatArray, duration_s: float) -> None:
        """Move the end effector to ``pose`` (4x4) in ``duration_s``: one waypoint,
        checked against the workspace box here and by the bridge's IK before it moves
        (``dry_run``: checked only)."""
        self._send([("move", pose, float(duration_s))], None)

    def _send(self, waypoints: list[tuple[str, Any, float]], stroke: Stroke | None) -> Any:
        for label, pose, _ in waypoints:
            x, y, z = (float(v) for v in pose[:3, 3])
            why = self.box.violation(x, y, z)
            if why:
                raise HardwareError(
                    f"widowx: {label} pose ({x:.3f}, {y:.3f}, {z:.3f}) is outside the "
                    f"workspace box: {why}; the arm did not move"
                )
        message: dict[str, Any] = {
            "type": "stroke",
            "execute": not self.params.dry_run,
            "waypoints": [
                {"label": label, "pose": [float(v) for v in pose.ravel()], "duration_s": d}
                for label, pose, d in waypoints
            ],
        }
        if stroke is not None:
            message["stroke"] = {
                "kind": stroke.kind,
                "start": list(stroke.start),
                "end": list(stroke.end),
                "yaw": stroke.yaw,
                "pin_along_motion": stroke.pin_along_motion,
            }
        timeout = sum(d for _, _, d in waypoints) + self.params.reply_margin_s
        reply = self.link.request(message, timeout_s=timeout)
        if not reply.get("ok"):
            where = "stopped" if reply.get("executed") else "refused it before moving"
            raise HardwareError(
                f"widowx bridge at {self.link.where} {where}: {reply.get('reason')}"
                + ("" if reply.get("executed") else "; the arm did not move")
            )
        return reply

    def close(self) -> None:
        """Stop the arm and close the link."""
        self.link.close()


def make_widowx(params: WidowXParams, ctx: RunContext) -> WidowXActuator:
    """Connect to the bridge and move the arm to its ready pose."""
    if isinstance(params.timing, dict):  # a resolved config gives the nested section as data
        try:
            params.timing = MotionTiming(**params.timing)
        except TypeError as exc:
            raise ConfigError(f"actuator.timing: {exc}") from None
    return WidowXActuator(params, ctx)


@hookimpl
def dough_register_actuators(register: Any) -> None:
    register(
        "widowx",
        make_widowx,
        config=WidowXParams,
        description="Interbotix WidowX-250s through servers/widowx_bridge (TCP)",
    )
