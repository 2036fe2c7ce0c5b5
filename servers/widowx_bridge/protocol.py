"""The WidowX bridge wire protocol (see PROTOCOL.md): framing, MACs, sequence numbers,
message checks and the bind policy.

Standard library only and Python 3.8+, so the same file runs on the ROS side (Noetic:
Python 3.8) and in dough_framework's client.
"""

from __future__ import annotations

import hashlib
import hmac
import ipaddress
import itertools
import json
import math
import re
import secrets
import struct
from typing import Any, Dict

VERSION = 1
MAX_BODY = 64 * 1024  # bytes of JSON in one frame
TAG_SIZE = 32  # HMAC-SHA256
HEADER = struct.Struct(">I")  # body length, big-endian
MIN_TOKEN_CHARS = 16
DEFAULT_PORT = 8765
TOKEN_ENV = "WIDOWX_BRIDGE_TOKEN"

CLIENT_TYPES = ("hello", "status", "stroke", "stop", "heartbeat", "bye")
MAX_WAYPOINTS = 128  # a reply reporting every one of them stays under MAX_BODY
MAX_DURATION_S = 60.0
MAX_DEPTH = 16  # JSON nesting (objects and arrays), checked before parsing
MAX_INT_DIGITS = 15  # integers of more digits are refused, so every one is a float too
MAX_INT = 10**MAX_INT_DIGITS
_LABEL_RE = re.compile(r"^[A-Za-z0-9_.:-]{1,32}$")

Message = Dict[str, Any]


class ProtocolError(Exception):
    """A message that must be rejected; ``code`` is the error code sent back and
    ``fatal`` says whether the connection must close (the stream cannot be trusted)."""

    def __init__(self, code: str, message: str, fatal: bool = False) -> None:
        super().__init__(message)
        self.code = code
        self.fatal = fatal


# ---------------------------------------------------------------------------- framing
def clean_token(token: str | None) -> str | None:
    """The token without surrounding whitespace (a file's newline, a pasted space); None
    when nothing is left."""
    return (token or "").strip() or None


def key_bytes(token: str | None) -> bytes:
    """The HMAC key of a token (empty without one: integrity only, loopback only)."""
    cleaned = clean_token(token)
    return b"" if cleaned is None else cleaned.encode("utf-8")


def tag(key: bytes, session: bytes, body: bytes) -> bytes:
    """HMAC-SHA256 over the session id and the JSON body."""
    return hmac.new(key, session + body, hashlib.sha256).digest()


def encode(message: Message, key: bytes, session: bytes) -> bytes:
    """One frame: body length, tag, JSON body."""
    body = json.dumps(message, separators=(",", ":"), allow_nan=False).encode("utf-8")
    if len(body) > MAX_BODY:
        raise ProtocolError("oversized", f"message of {len(body)} bytes exceeds {MAX_BODY}")
    return HEADER.pack(len(body)) + tag(key, session, body) + body


class Decoder:
    """Splits a byte stream into verified JSON messages, one at a time.

    :meth:`next` raises :class:`ProtocolError`: ``oversized`` and ``auth`` are fatal (the
    stream cannot be resynchronised or trusted), ``malformed`` is not (the frame is
    consumed and the next one can be read).
    """

    def __init__(self, key: bytes) -> None:
        self.key = key
        self.session = b""
        self._buffer = b""

    def feed(self, data: bytes) -> None:
        self._buffer += data

    def next(self) -> Message | None:
        """The next complete message, None until more bytes are fed."""
        if len(self._buffer) < HEADER.size:
            return None
        (size,) = HEADER.unpack_from(self._buffer)
        if size > MAX_BODY:
            raise ProtocolError(
                "oversized", f"frame of {size} bytes exceeds {MAX_BODY}", fatal=True
            )
        end = HEADER.size + TAG_SIZE + size
        if len(self._buffer) < end:
            return None
        got = self._buffer[HEADER.size : HEADER.size + TAG_SIZE]
        body = self._buffer[HEADER.size + TAG_SIZE : end]
        self._buffer = self._buffer[end:]
        if not hmac.compare_digest(got, tag(self.key, self.session, body)):
            raise ProtocolError("auth", "bad message tag (wrong or missing token?)", fatal=True)
        return parse_body(body)


#: A JSON string, its closing quote optional (an unterminated one runs to the end): one
#: left-to-right pass, linear in the body (no match is ever retried from inside another).
_STRING_RE = re.compile(rb'"[^"\\]*(?:\\.[^"\\]*)*"?', re.DOTALL)
_NOT_BRACKETS = bytes(b for b in range(256) if b not in b"[]{}")
_OPENERS = b"[{"


def nesting_depth(body: bytes) -> int:
    """The deepest nesting of arrays and objects in a JSON text, without parsing it, in
    linear time. Strings are cut out the way a JSON parser reads them (left to right), so
    brackets inside them do not count; up to the parser's first error it sees the same
    brackets, so it never nests deeper than this."""
    brackets = _STRING_RE.sub(b"", body).translate(None, _NOT_BRACKETS)
    steps = (1 if c in _OPENERS else -1 for c in brackets)
    return max(itertools.accumulate(steps), default=0)


def _parse_int(text: str) -> int:
    if len(text.lstrip("-")) > MAX_INT_DIGITS:
        raise ValueError(f"an integer of {len(text)} characters (at most {MAX_INT_DIGITS} digits)")
    return int(text)


def _parse_float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise ValueError(f"number {brief(text)} is out of range")
    return value


def _reject_constant(name: str) -> float:
    raise ValueError("non-finite number " + name)


def parse_body(body: bytes) -> Message:
    """The JSON object of a frame body (strict: UTF-8, at most MAX_DEPTH levels, integers
    of at most MAX_INT_DIGITS digits, finite numbers only, an object)."""
    depth = nesting_depth(body)
    if depth > MAX_DEPTH:
        raise ProtocolError("malformed", f"JSON nested {depth} levels deep (at most {MAX_DEPTH})")
    try:
        message = json.loads(
            body.decode("utf-8"),
            parse_int=_parse_int,
            parse_float=_parse_float,
            parse_constant=_reject_constant,
        )
    except ValueError as exc:  # UnicodeDecodeError and JSONDecodeError are ValueErrors
        raise ProtocolError("malformed", f"not a JSON message: {brief(str(exc))}") from None
    if not isinstance(message, dict):
        raise ProtocolError("malformed", "a message must be a JSON object")
    return message


def brief(value: Any, limit: int = 40) -> str:
    """``value`` as short text for an error message (a client's value can be long)."""
    text = value if isinstance(value, str) else repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


# ---------------------------------------------------------------------------- sequencing
class SequenceCheck:
    """Sequence numbers of one direction: 1, 2, 3, ... with nothing repeated or skipped.

    A message carrying the expected number consumes it, whether its content is then
    accepted or not; a repeated, old or skipped-ahead number is rejected and consumes
    nothing.
    """

    def __init__(self) -> None:
        self.expected = 1

    def check(self, message: Message) -> int:
        seq = message.get("seq")
        if not isinstance(seq, int) or isinstance(seq, bool):
            raise ProtocolError("malformed", "missing or non-integer 'seq'")
        if seq != self.expected:
            kind = "duplicate or old" if seq < self.expected else "out-of-order"
            raise ProtocolError("sequence", f"{kind} seq {seq}, expected {self.expected}")
        self.expected += 1
        return seq


class Counter:
    """Sequence numbers of the messages we send."""

    def __init__(self) -> None:
        self._next = 1

    def next(self) -> int:
        value = self._next
        self._next += 1
        return value


# ---------------------------------------------------------------------------- checks
def _is_number(value: Any) -> bool:
    """A finite JSON number (bounded ints: a huge int would overflow a float)."""
    if isinstance(value, bool):
        return False
    if isinstance(value, int):
        return -MAX_INT < value < MAX_INT
    return isinstance(value, float) and math.isfinite(value)


def _numbers(value: Any, n: int, what: str) -> list[float]:
    if not isinstance(value, list) or len(value) != n or not all(_is_number(v) for v in value):
        raise ProtocolError("malformed", f"{what} must be a list of {n} finite numbers")
    return [float(v) for v in value]


def check_client_message(message: Message) -> str:
    """The type of a client message whose fields are all well-formed (else raises)."""
    kind = message.get("type")
    if not isinstance(kind, str) or kind not in CLIENT_TYPES:
        raise ProtocolError("malformed", f"unknown message type {brief(kind)}")
    version = message.get("v")
    if not isinstance(version, int) or isinstance(version, bool) or version != VERSION:
        raise ProtocolError(
            "version", f"protocol version {brief(version)}, this bridge speaks {VERSION}"
        )
    if kind == "hello":
        nonce = message.get("nonce")
        if not isinstance(nonce, str) or not 16 <= len(nonce) <= 64:
            raise ProtocolError("malformed", "hello needs a 'nonce' of 16-64 characters")
    if kind == "stroke":
        check_stroke(message)
    return str(kind)


def check_stroke(message: Message) -> None:
    """The fields of a stroke request (waypoints, execute, optional stroke)."""
    if not isinstance(message.get("execute"), bool):
        raise ProtocolError("malformed", "stroke needs 'execute': true or false")
    waypoints = message.get("waypoints")
    if not isinstance(waypoints, list) or not 1 <= len(waypoints) <= MAX_WAYPOINTS:
        raise ProtocolError("malformed", f"stroke needs 1-{MAX_WAYPOINTS} 'waypoints'")
    for k, waypoint in enumerate(waypoints):
        if not isinstance(waypoint, dict):
            raise ProtocolError("malformed", f"waypoint {k} must be an object")
        label = waypoint.get("label")
        if not isinstance(label, str) or _LABEL_RE.match(label) is None:
            raise ProtocolError(
                "malformed", f"waypoint {k} needs a 'label' of 1-32 letters, digits or _.:-"
            )
        pose = _numbers(waypoint.get("pose"), 16, f"waypoint {k} 'pose'")
        if pose[12:] != [0.0, 0.0, 0.0, 1.0] or not _is_rotation(pose):
            raise ProtocolError("malformed", f"waypoint {k} 'pose' is not a rigid transform")
        (duration,) = _numbers([waypoint.get("duration_s")], 1, f"waypoint {k} 'duration_s'")
        if not 0.0 < duration <= MAX_DURATION_S:
            raise ProtocolError(
                "malformed", f"waypoint {k} 'duration_s' must be in (0, {MAX_DURATION_S:g}]"
            )
    stroke = message.get("stroke")
    if stroke is not None:
        kind = stroke.get("kind") if isinstance(stroke, dict) else None
        if not isinstance(kind, str) or not 0 < len(kind) <= 32:
            raise ProtocolError("malformed", "'stroke' must be an object with a 'kind'")
        _numbers(stroke.get("start"), 3, "stroke 'start'")
        _numbers(stroke.get("end"), 3, "stroke 'end'")
        _numbers([stroke.get("yaw")], 1, "stroke 'yaw'")
        if not isinstance(stroke.get("pin_along_motion", False), bool):
            raise ProtocolError("malformed", "stroke 'pin_along_motion' must be a boolean")


def _is_rotation(pose: list[float]) -> bool:
    rows = [pose[0:3], pose[4:7], pose[8:11]]
    for i in range(3):
        for j in range(3):
            dot = sum(rows[i][k] * rows[j][k] for k in range(3))
            if abs(dot - (1.0 if i == j else 0.0)) > 1e-6:
                return False
    det = (
        rows[0][0] * (rows[1][1] * rows[2][2] - rows[1][2] * rows[2][1])
        - rows[0][1] * (rows[1][0] * rows[2][2] - rows[1][2] * rows[2][0])
        + rows[0][2] * (rows[1][0] * rows[2][1] - rows[1][1] * rows[2][0])
    )
    return abs(det - 1.0) < 1e-6


def matrix(pose: list[float]) -> list[list[float]]:
    """A row-major 16-list as a 4x4 nested list."""
    return [pose[0:4], pose[4:8], pose[8:12], pose[12:16]]


# ---------------------------------------------------------------------------- security
def is_loopback(host: str) -> bool:
    """True for addresses that only this machine can reach (127.0.0.0/8, ::1,
    'localhost'); an empty host (all interfaces) and other names are not."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def check_bind(host: str, token: str | None) -> None:
    """The bind policy: loopback needs nothing, any other interface needs a token of at
    least MIN_TOKEN_CHARS characters that are not whitespace. Raises ValueError (one
    line) saying what to do."""
    if is_loopback(host):
        return
    strength = len("".join((token or "").split()))
    if strength == 0:
        raise ValueError(
            f"refusing to bind {host!r} without a token (none given, or only whitespace): "
            f"a socket that moves an arm must not be open to the network; set {TOKEN_ENV} "
            f"or --token-file (at least {MIN_TOKEN_CHARS} characters), or bind 127.0.0.1"
        )
    if strength < MIN_TOKEN_CHARS:
        raise ValueError(
            f"refusing to bind {host!r}: the token has {strength} characters that are not "
            f"whitespace; use at least {MIN_TOKEN_CHARS} (e.g. "
            "python3 -c 'import secrets; print(secrets.token_hex(16))')"
        )


def new_nonce() -> str:
    return secrets.token_hex(16)


def error(seq: int, re: int | None, code: str, text: str, time_s: float) -> Message:
    """An error message of the bridge."""
    return {
        "v": VERSION,
        "seq": seq,
        "type": "error",
        "re": re,
        "code": code,
        "message": text,
        "time_s": time_s,
    }
