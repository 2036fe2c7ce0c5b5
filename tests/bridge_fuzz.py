"""Seeded, bounded fuzzing of the WidowX bridge over loopback (the test and the bench).

Each case is one hostile frame (random bytes, JSON-ish garbage, huge or non-finite
numbers, deep nesting, quote storms, wrong types in real messages, cut-off text, bad
tags, bad lengths, truncated frames, unframed binary) on a fuzzing connection, most of
which said ``hello`` first. After each case a probe (a message with a sequence number far ahead,
which every state answers with error ``sequence`` and which changes nothing) must be
answered, or the bridge must have closed the link; a truncated frame or unframed bytes
end their connection instead (the bridge must then hang up). After each batch of cases:
no reply is an internal error, every error code is a documented one, a fresh client is
answered, and a ``stop`` during its stroke stops it.
"""

from __future__ import annotations

import contextlib
import functools
import json
import random
import socket
import time
from dataclasses import dataclass, field
from typing import Any

from dough_framework.servers.widowx_bridge import protocol
from dough_framework.servers.widowx_bridge.server import BridgeServer
from widowx_helpers import ROLL, RawClient, stroke_message

from dough_framework.robot.arm import MotionTiming

#: The codes PROTOCOL.md documents for what a client may send ("internal" is a bug).
CODES = {
    "malformed",
    "sequence",
    "hello_first",
    "busy",
    "version",
    "oversized",
    "auth",
    "hello_timeout",
}
#: A stroke of 19.5 s arm time (about 1 s at the fuzz bridge's time scale): still
#: running when the stop arrives.
SLOW = MotionTiming(approach_s=1.5, descend_s=4.5, wait_s=1.5, roll_s=7.5, lift_s=3.0, ready_s=1.5)
TIME_SCALE = 0.05  # wall seconds per arm second in the fuzz bridge
PROBE_SEQ = 10**15 - 1  # the largest sequence number the bridge reads
ANSWER_S = 3.0  # how long the bridge may take to answer a probe or to hang up


@dataclass
class Tally:
    """What a fuzz run did and saw."""

    cases: int = 0
    batches: int = 0
    connections: int = 0
    closed_by_bridge: int = 0
    replies: dict[str, int] = field(default_factory=dict)

    def count(self, message: dict[str, Any]) -> None:
        key = message.get("code") or message.get("type") or "?"
        self.replies[key] = self.replies.get(key, 0) + 1


def _is_probe_answer(message: dict[str, Any]) -> bool:
    return message.get("code") == "sequence" and f"seq {PROBE_SEQ}," in message["message"]


class FuzzLink:
    """One fuzzing connection: sends anything, reads whatever comes back."""

    def __init__(self, address: tuple[str, int], greet: bool, rng: random.Random) -> None:
        self.sock = socket.create_connection(address, timeout=2.0)
        self.sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)  # no Nagle wait
        self.rng = rng
        self.decoder = protocol.Decoder(b"")
        self.session = b""
        self.seq = 0  # the last sequence number the bridge consumed
        self.closed = False
        self.replies: list[dict[str, Any]] = []
        if greet:
            hello = {"v": 1, "seq": 1, "type": "hello", "nonce": protocol.new_nonce()}
            self.send(self.frame(json.dumps(hello).encode()))
            self.wait_reply()

    def frame(self, body: bytes, good_tag: bool = True) -> bytes:
        tag = protocol.tag(b"", self.session, body) if good_tag else self.rng.randbytes(32)
        return protocol.HEADER.pack(len(body)) + tag + body

    def send(self, data: bytes) -> None:
        with contextlib.suppress(OSError):  # the bridge closed: the reads will say so
            self.sock.sendall(data)

    def _read(self, deadline: float) -> None:
        """Read one chunk (waiting until ``deadline``) and decode every reply in it."""
        self.sock.settimeout(max(1e-3, deadline - time.monotonic()))
        try:
            data = self.sock.recv(1 << 20)
        except TimeoutError:
            return
        except OSError:
            data = b""
        if not data:
            self.closed = True
            return
        self.decoder.feed(data)
        while (message := self.decoder.next()) is not None:
            if message.get("type") == "heartbeat":
                continue
            self.replies.append(message)
            if message.get("type") == "hello" and "session" in message:
                self.session = self.decoder.session = message["session"].encode()
            if _is_probe_answer(message):
                self.seq = int(message["message"].rsplit("expected ", 1)[1]) - 1

    def wait_reply(self) -> None:
        """Wait for one more reply, or for the bridge to hang up."""
        seen = len(self.replies)
        deadline = time.monotonic() + ANSWER_S
        while len(self.replies) == seen and not self.closed:
            assert time.monotonic() < deadline, "the bridge neither answered nor hung up"
            self._read(deadline)

    def probe(self) -> None:
        """The probe: answered (every earlier frame was handled) or the link closed."""
        body = json.dumps({"v": 1, "seq": PROBE_SEQ, "type": "status"}).encode()
        self.send(self.frame(body))
        deadline = time.monotonic() + ANSWER_S
        while not self.closed and not any(_is_probe_answer(m) for m in self.replies):
            assert time.monotonic() < deadline, "the bridge neither answered nor hung up"
            self._read(deadline)
        self.replies = [m for m in self.replies if not _is_probe_answer(m)]

    def finish(self) -> list[dict[str, Any]]:
        """Close our side and read every reply until the bridge hangs up."""
        with contextlib.suppress(OSError):
            self.sock.shutdown(socket.SHUT_WR)
        deadline = time.monotonic() + ANSWER_S
        while not self.closed:
            assert time.monotonic() < deadline, "the bridge did not hang up"
            self._read(deadline)
        self.sock.close()
        return self.replies


# ---------------------------------------------------------------------------- cases
def _scalar(rng: random.Random) -> Any:
    return rng.choice(
        [
            None,
            True,
            False,
            0,
            -1,
            rng.randint(-(10**15) + 1, 10**15 - 1),
            rng.uniform(-1e308, 1e308),
            rng.random(),
            "",
            "x" * rng.randint(1, 200),
            "\u00e9\ud800",
            [],
            {},
        ]
    )


def _garbage(rng: random.Random, depth: int = 0) -> Any:
    roll = rng.random()
    if depth > 4 or roll < 0.5:
        return _scalar(rng)
    if roll < 0.75:
        return [_garbage(rng, depth + 1) for _ in range(rng.randint(0, 5))]
    keys = ["v", "seq", "type", "execute", "waypoints", "pose", "label", "nonce", "x"]
    return {rng.choice(keys): _garbage(rng, depth + 1) for _ in range(rng.randint(0, 5))}


@functools.lru_cache(maxsize=2)
def _roll_text(slow: bool = False) -> str:
    """The paper's roll as a request (planned once: planning is not what is fuzzed)."""
    return json.dumps(stroke_message(ROLL, timing=SLOW if slow else None))


def _valid(rng: random.Random, seq: int) -> dict[str, Any]:
    kind = rng.choice(["stroke", "stroke", "status", "stop", "heartbeat", "hello", "bye"])
    message: dict[str, Any] = {"v": 1, "seq": seq, "type": kind}
    if kind == "stroke":
        message.update(json.loads(_roll_text()), execute=rng.random() < 0.5)
    elif kind == "hello":
        message["nonce"] = protocol.new_nonce()
    return message


def _mutate(rng: random.Random, value: Any) -> Any:
    """``value`` with one node somewhere inside replaced by garbage."""
    if isinstance(value, dict) and value and rng.random() < 0.7:
        key = rng.choice(list(value))
        return {**value, key: _mutate(rng, value[key])}
    if isinstance(value, list) and value and rng.random() < 0.7:
        k = rng.randrange(len(value))
        return value[:k] + [_mutate(rng, value[k])] + value[k + 1 :]
    return _garbage(rng)


_HUGE_NUMBERS = ["1" * 400, "-" + "9" * 30, "1e400", "-1e999", "NaN", "Infinity", "1" * 4000]


def _huge(rng: random.Random, text: str) -> bytes:
    """``text`` with one of its numbers replaced by a huge or non-finite one."""
    starts = [k for k, c in enumerate(text) if c.isdigit() and not text[k - 1].isdigit()]
    at = rng.choice(starts)
    end = at
    while end < len(text) and (text[end].isdigit() or text[end] in ".e-+"):
        end += 1
    return (text[:at] + rng.choice(_HUGE_NUMBERS) + text[end:]).encode()


def _deep(rng: random.Random) -> bytes:
    """Deep nesting, or a storm of quotes and escapes for the scan that measures it."""
    depth = rng.choice([17, 100, 1000, 5000, 30000])
    roll = rng.random()
    if roll < 0.4:
        return b"[" * depth + b"]" * depth
    if roll < 0.6:
        return rng.choice([b'"', b"["]) + rng.choice([b'\\"', b'"\\', b'["', b"\\"]) * depth
    inner = b'{"v": 1, "seq": 1, "type": "status", "x": ' * min(depth, 1400)
    return inner + b"1" + b"}" * min(depth, 1400)


@dataclass
class Case:
    """One hostile frame: its bytes, whether it may change the session (a hello: its
    reply must be read before the next frame is tagged) and whether it breaks the
    framing (the connection ends after it)."""

    data: bytes
    hello: bool = False
    last: bool = False


def case(rng: random.Random, link: FuzzLink) -> Case:
    """One hostile frame for ``link`` (tagged for its session unless the tag is the point)."""
    kind = rng.random()
    seq = link.seq + 1
    message = _valid(rng, seq)
    hello = message["type"] == "hello"
    text = json.dumps(message)
    if kind < 0.10:  # random bytes in a well-tagged frame
        return Case(link.frame(rng.randbytes(rng.randint(0, 300))))
    if kind < 0.30:  # JSON-ish garbage
        return Case(link.frame(json.dumps(_garbage(rng)).encode()))
    if kind < 0.50:  # a real message with a wrong type somewhere
        return Case(link.frame(json.dumps(_mutate(rng, message)).encode()), hello=hello)
    if kind < 0.62:  # huge or non-finite numbers
        return Case(link.frame(_huge(rng, text)), hello=hello)
    if kind < 0.70:
        return Case(link.frame(_deep(rng)))
    if kind < 0.78:  # a real message, its text cut off or spliced
        cut = rng.randrange(len(text))
        return Case(link.frame(text[:cut].encode() + rng.randbytes(rng.randint(0, 3))))
    if kind < 0.88:  # well-formed (advances the session, exercises the state machine)
        return Case(link.frame(text.encode()), hello=hello)
    if kind < 0.92:  # a bad tag: fatal
        return Case(link.frame(text.encode(), good_tag=False))
    if kind < 0.95:  # a length beyond the limit: fatal
        size = rng.randint(protocol.MAX_BODY + 1, 2**32 - 1)
        return Case(protocol.HEADER.pack(size) + b"\0" * 40)
    if kind < 0.98:  # a truncated frame: the bridge waits for the rest
        whole = link.frame(text.encode())
        return Case(whole[: rng.randrange(1, len(whole))], last=True)
    return Case(rng.randbytes(rng.randint(1, 100)), last=True)  # unframed binary


# ---------------------------------------------------------------------------- checks
def check_fresh_client(bridge: BridgeServer) -> None:
    """A fresh client is answered, its stroke starts, and ``stop`` stops it."""
    client = RawClient(bridge.address)
    client.sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    try:
        assert client.hello()["ok"]
        client.send({"type": "status"})
        assert client.read()["type"] == "status"
        commands = bridge.backend.commands
        stroke_seq = client.send(json.loads(_roll_text(slow=True)))
        deadline = time.monotonic() + 5.0
        while bridge.backend.commands == commands:
            assert time.monotonic() < deadline, "the stroke did not start"
            time.sleep(0.002)
        rolled = len(bridge.backend.world.strokes)
        stop_seq = client.send({"type": "stop"})
        replies = {m.get("re"): m for m in (client.read(5.0), client.read(5.0))}
        assert replies[stroke_seq]["reason"] == "stopped", replies
        assert replies[stop_seq]["was_moving"]
        assert len(bridge.backend.world.strokes) == rolled  # the stopped stroke never rolled
        client.send({"type": "bye"})
        assert client.closed_by_peer()
    finally:
        client.close()


def run(bridge: BridgeServer, cases: int, seed: int, batch: int = 100) -> Tally:
    """``cases`` hostile frames in batches, each batch followed by the checks."""
    rng = random.Random(seed)
    tally = Tally()
    while tally.cases < cases:
        replies: list[dict[str, Any]] = []
        link: FuzzLink | None = None
        for _ in range(min(batch, cases - tally.cases)):
            if link is None or link.closed:
                if link is not None:
                    tally.closed_by_bridge += 1
                    replies += link.finish()
                link = FuzzLink(bridge.address, greet=rng.random() < 0.8, rng=rng)
                tally.connections += 1
            hostile = case(rng, link)
            link.send(hostile.data)
            tally.cases += 1
            if hostile.last:
                replies += link.finish()
                link = None
                continue
            if hostile.hello:
                link.wait_reply()
            link.probe()
        if link is not None:
            replies += link.finish()
        for message in replies:
            tally.count(message)
            if message.get("type") == "error":
                assert message["code"] in CODES, message
        assert not any("internal error" in s for s in bridge.stops), bridge.stops
        check_fresh_client(bridge)
        tally.batches += 1
    return tally
