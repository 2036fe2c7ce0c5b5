"""The bridge server: one client at a time, heartbeats both ways, the arm stopped
whenever the link drops. Standard library only (Python 3.8+)."""

from __future__ import annotations

import contextlib
import logging
import select
import socket
import threading
import time
from typing import Any

from . import motion
from .protocol import (
    VERSION,
    Counter,
    Decoder,
    Message,
    ProtocolError,
    SequenceCheck,
    check_bind,
    check_client_message,
    encode,
    error,
    key_bytes,
    new_nonce,
)

log = logging.getLogger("widowx_bridge")


class BridgeServer:
    """Listens on ``host:port`` (port 0 picks a free one; see :attr:`address`).

    Refuses to bind a non-loopback interface without a token (``check_bind``).
    """

    def __init__(
        self,
        backend: motion.Backend,
        host: str = "127.0.0.1",
        port: int = 8765,
        token: str | None = None,
        heartbeat_s: float = 0.2,
        link_timeout_s: float = 1.0,
        box: motion.Box = motion.DEFAULT_BOX,
        period_s: float = 0.05,
    ) -> None:
        check_bind(host, token)
        if not 0 < heartbeat_s < link_timeout_s:
            raise ValueError("heartbeat_s must be positive and below link_timeout_s")
        self.backend = backend
        self.key = key_bytes(token)
        self.heartbeat_s = heartbeat_s
        self.link_timeout_s = link_timeout_s
        self.box = box
        self.period_s = period_s
        self.lock = threading.Lock()  # one motion at a time, on the backend
        self.stops: list[str] = []  # why the arm was stopped, in order (for logs/tests)
        family = socket.AF_INET6 if ":" in host else socket.AF_INET
        self._listener = socket.socket(family, socket.SOCK_STREAM)
        self._listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self._listener.bind((host, port))
        self._listener.listen(2)
        self._listener.settimeout(0.1)
        self.address: tuple[str, int] = self._listener.getsockname()[:2]
        self._closing = threading.Event()
        self._session: Session | None = None
        self._thread: threading.Thread | None = None

    def start(self) -> BridgeServer:
        """Serve in a daemon thread (returns self)."""
        self._thread = threading.Thread(target=self.serve_forever, name="bridge", daemon=True)
        self._thread.start()
        return self

    def serve_forever(self) -> None:
        while not self._closing.is_set():
            try:
                conn, peer = self._listener.accept()
            except TimeoutError:
                continue
            except OSError:
                break
            active = self._session
            if active is not None and active.alive:
                _refuse(conn, self.key, "busy", "another client is connected", self.backend)
                continue
            session = Session(self, conn, peer)
            session.start()
            self._session = session

    def stopped(self, reason: str) -> None:
        self.stops.append(reason)
        log.warning("arm stopped: %s", reason)

    def close(self) -> None:
        """Stop accepting, drop the client (the arm is held) and close the backend."""
        self._closing.set()
        self._listener.close()
        if self._session is not None:
            self._session.drop("the bridge is shutting down")
            self._session.join()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        self.backend.close()


def _refuse(conn: socket.socket, key: bytes, code: str, text: str, backend: Any) -> None:
    try:
        conn.settimeout(0.5)
        conn.sendall(encode(error(1, None, code, text, backend.now()), key, b""))
    except OSError:
        pass
    finally:
        conn.close()


class Session:
    """One client connection: a reader, a heartbeat sender and at most one motion."""

    def __init__(self, server: BridgeServer, conn: socket.socket, peer: Any) -> None:
        self.server = server
        self.backend = server.backend
        self.conn = conn
        self.peer = peer
        self.alive = True
        self.decoder = Decoder(server.key)
        self.incoming = SequenceCheck()
        self.outgoing = Counter()
        self.session = b""
        self.greeted = False
        self._send_lock = threading.Lock()
        self._dropped = threading.Event()
        self._motion_stop = threading.Event()
        self._motion: threading.Thread | None = None
        self._moving = threading.Event()  # set from the start of a stroke to its reply
        self._threads: list[threading.Thread] = []
        self.last_rx = time.monotonic()
        conn.settimeout(server.link_timeout_s)

    def start(self) -> None:
        for target, name in ((self._read_loop, "reader"), (self._heartbeat_loop, "heartbeat")):
            thread = threading.Thread(target=target, name="bridge-" + name, daemon=True)
            self._threads.append(thread)
            thread.start()

    def join(self) -> None:
        for thread in self._threads:
            thread.join(timeout=2.0)

    # ------------------------------------------------------------------ sending
    def send(self, message: dict[str, Any]) -> None:
        with self._send_lock:
            if self._dropped.is_set():
                return
            message["v"] = VERSION
            message["seq"] = self.outgoing.next()
            message.setdefault("time_s", self.backend.now())
            try:
                self.conn.sendall(encode(message, self.server.key, self.session))
            except OSError as exc:
                reason = f"send failed: {exc}"
                threading.Thread(target=self.drop, args=(reason,), daemon=True).start()

    def _error(self, re: int | None, exc: ProtocolError) -> None:
        self.send(error(0, re, exc.code, str(exc), self.backend.now()))

    # ------------------------------------------------------------------ loops
    def _heartbeat_loop(self) -> None:
        while not self._dropped.wait(self.server.heartbeat_s):
            if self.greeted:
                self.send({"type": "heartbeat", "busy": self._busy()})

    def _read_loop(self) -> None:
        try:
            while not self._dropped.is_set():
                quiet = time.monotonic() - self.last_rx
                if quiet > self.server.link_timeout_s:
                    self.drop(f"no message from the client for {quiet:.1f} s")
                    return
                ready = select.select([self.conn], [], [], 0.05)[0]
                if not ready:
                    continue
                data = self.conn.recv(65536)
                if not data:
                    self.drop("the client closed the connection")
                    return
                self.decoder.feed(data)
                self._drain()
        except (OSError, ValueError) as exc:
            self.drop(f"link error: {exc}")

    def _drain(self) -> None:
        while not self._dropped.is_set():
            try:
                message = self.decoder.next()
            except ProtocolError as exc:
                self._error(None, exc)
                if exc.fatal:
                    self.drop(f"{exc.code}: {exc}")
                    return
                continue
            if message is None:
                return
            self.last_rx = time.monotonic()
            self._handle(message)

    # ------------------------------------------------------------------ messages
    def _handle(self, message: Message) -> None:
        seq = message.get("seq") if isinstance(message.get("seq"), int) else None
        try:
            self.incoming.check(message)
            kind = check_client_message(message)
            if kind == "hello" and self.greeted:
                raise ProtocolError("malformed", "hello was already sent")
            if kind != "hello" and not self.greeted:
                raise ProtocolError("hello_first", "the first message must be hello")
        except ProtocolError as exc:
            self._error(seq, exc)
            if exc.code == "version":
                self.drop(f"client speaks protocol {message.get('v')!r}")
            return
        assert seq is not None
        if kind == "hello":
            self._hello(seq, message)
        elif kind == "status":
            self.send(
                {
                    "type": "status",
                    "re": seq,
                    "ok": True,
                    "busy": self._busy(),
                    "joints": self.backend.joints(),
                    "last_stop": self.server.stops[-1] if self.server.stops else None,
                }
            )
        elif kind == "stroke":
            self._stroke(seq, message)
        elif kind == "stop":
            was_moving = self._stop_motion()
            self.send({"type": "stop", "re": seq, "ok": True, "was_moving": was_moving})
        elif kind == "bye":
            self.drop("the client said bye")

    def _hello(self, seq: int, message: Message) -> None:
        session = new_nonce()
        self.send(
            {
                "type": "hello",
                "re": seq,
                "ok": True,
                "server": "widowx_bridge",
                "backend": self.backend.name,
                "robot": self.backend.robot,
                "clock": self.backend.clock,
                "nonce": message["nonce"],
                "session": session,
                "heartbeat_s": self.server.heartbeat_s,
                "link_timeout_s": self.server.link_timeout_s,
                "box": self.server.box.as_list(),
            }
        )
        with self._send_lock:
            self.session = self.decoder.session = session.encode("ascii")
        self.greeted = True
        log.info("client %s connected (backend %s)", self.peer, self.backend.name)

    def _busy(self) -> bool:
        return self._moving.is_set()

    def _stroke(self, seq: int, message: Message) -> None:
        if self._busy() or not self.server.lock.acquire(blocking=False):
            self._error(seq, ProtocolError("busy", "a stroke is still executing"))
            return
        try:
            ok, results, plan = motion.solve(self.backend, message["waypoints"], self.server.box)
        except Exception:
            self.server.lock.release()
            raise
        reply: dict[str, Any] = {"type": "stroke", "re": seq, "ik": results, "executed": False}
        if not ok or not message["execute"]:
            self.server.lock.release()
            failed = [r for r in results if not r["ok"]]
            reply.update(ok=ok, reason="; ".join(f"{r['label']}: {r['reason']}" for r in failed))
            self.send(reply)
            return
        self._motion_stop.clear()
        self._moving.set()
        thread = threading.Thread(
            target=self._execute, args=(message, plan, reply), name="bridge-motion", daemon=True
        )
        thread.start()
        self._motion = thread

    def _execute(self, message: Message, plan: list[Any], reply: dict[str, Any]) -> None:
        started = self.backend.now()
        try:
            why = motion.run(self.backend, plan, self._motion_stop, self.server.period_s)
            extra = self.backend.finish(message, completed=not why)
        except Exception as exc:  # a driver failure must still stop the arm and answer
            self.backend.hold()
            why, extra = f"backend error: {exc}", {}
        finally:
            self.server.lock.release()
        if why:
            self.server.stopped(f"stroke {reply['re']}: {why}")
        reply.update(extra)
        reply.update(
            executed=True,
            ok=not why and extra.get("ok", True),
            completed=not why,
            reason=why or extra.get("reason", ""),
            duration_s=extra.get("duration_s", self.backend.now() - started),
        )
        self._moving.clear()
        self.send(reply)

    def _stop_motion(self) -> bool:
        thread = self._motion
        moving = self._moving.is_set()
        self._motion_stop.set()
        if thread is not None and thread is not threading.current_thread():
            thread.join(timeout=5.0)
        return moving

    def drop(self, reason: str) -> None:
        """Close the link; a running stroke is stopped and the arm held."""
        if self._dropped.is_set():
            return
        self._dropped.set()
        self.alive = False
        if self._stop_motion():
            self.server.stopped("link dropped mid-stroke: " + reason)
        else:
            self.backend.hold()
        log.warning("client %s: %s", self.peer, reason)
        with contextlib.suppress(OSError):
            self.conn.close()
