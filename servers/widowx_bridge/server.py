"""The bridge server: one client at a time, heartbeats both ways, the arm stopped
whenever the link drops. Standard library only (Python 3.8+).

Fail-safe by construction: every session's reader ends the session on any exception
(and the arm is held), the motion streams only while that reader runs (a watchdog
checked at every set-point), and a connection holds the client slot only once its
``hello`` was accepted.
"""

from __future__ import annotations

import contextlib
import logging
import math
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

#: How long a new connection waits for a connected client to finish leaving (its
#: ``bye`` or close still in flight) before it is refused ``busy``.
LEAVE_GRACE_S = 0.5
#: The longest ``link_timeout_s`` the bridge takes: silence longer than this always stops
#: the arm.
MAX_LINK_TIMEOUT_S = 10.0


class BridgeServer:
    """Listens on ``host:port`` (port 0 picks a free one; see :attr:`address`).

    Refuses to bind a non-loopback interface without a token (``check_bind``). At most
    one client holds the arm: the one whose ``hello`` was accepted. Up to
    ``max_pending`` connections may wait for their ``hello`` meanwhile, each at most
    ``hello_timeout_s``; one more evicts the oldest of them.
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
        hello_timeout_s: float = 2.0,
        max_pending: int = 4,
    ) -> None:
        check_bind(host, token)
        if not 0 <= port <= 65535:
            raise ValueError(f"port {port} is not a TCP port (0-65535; 0 picks a free one)")
        times = {
            "heartbeat_s": heartbeat_s,
            "link_timeout_s": link_timeout_s,
            "period_s": period_s,
            "hello_timeout_s": hello_timeout_s,
        }
        for name, value in times.items():
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} = {value} must be a positive, finite number of seconds")
        if link_timeout_s > MAX_LINK_TIMEOUT_S:  # the fail-safe must not be turned off
            raise ValueError(
                f"link_timeout_s = {link_timeout_s:g} s is above {MAX_LINK_TIMEOUT_S:g} s: a "
                "lost link must stop the arm within seconds"
            )
        if heartbeat_s >= link_timeout_s:
            raise ValueError("heartbeat_s must be below link_timeout_s")
        if max_pending < 1:
            raise ValueError("max_pending must be >= 1")
        self.backend = backend
        self.key = key_bytes(token)
        self.heartbeat_s = heartbeat_s
        self.link_timeout_s = link_timeout_s
        self.hello_timeout_s = hello_timeout_s
        self.max_pending = max_pending
        self.box = box
        self.period_s = period_s
        self.lock = threading.Lock()  # one motion at a time, on the backend
        self.stops: list[str] = []  # why the arm was stopped, in order (for logs/tests)
        family = socket.AF_INET6 if ":" in host else socket.AF_INET
        self._listener = socket.socket(family, socket.SOCK_STREAM)
        self._listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self._listener.bind((host, port))
        self._listener.listen(8)
        self._listener.settimeout(0.1)
        self.address: tuple[str, int] = self._listener.getsockname()[:2]
        self._closing = threading.Event()
        self._slot = threading.Condition()  # guards _active and _pending
        self._active: Session | None = None  # the client whose hello was accepted
        self._pending: list[Session] = []  # connected, no hello yet, oldest first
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
            except socket.timeout:
                continue
            except OSError:
                break
            session = Session(self, conn, peer)
            with self._slot:
                self._pending = [s for s in self._pending if s.alive]
                evicted = self._pending[: max(0, len(self._pending) + 1 - self.max_pending)]
                self._pending = self._pending[len(evicted) :] + [session]
            for old in evicted:
                old.drop("evicted: newer connections arrived before it said hello")
            session.start()

    # ------------------------------------------------------------------ the client slot
    def wait_slot(self, timeout_s: float) -> bool:
        """Wait until no accepted client is connected; False after ``timeout_s``."""
        with self._slot:
            return self._slot.wait_for(lambda: not _holds(self._active), timeout_s)

    def claim(self, session: Session) -> bool:
        """Give ``session`` the slot unless another accepted client still holds it."""
        with self._slot:
            if _holds(self._active) and self._active is not session:
                return False
            self._active = session
            if session in self._pending:
                self._pending.remove(session)
            return True

    def release(self, session: Session) -> None:
        """Free whatever ``session`` held (the slot or a pending place)."""
        with self._slot:
            if self._active is session:
                self._active = None
            if session in self._pending:
                self._pending.remove(session)
            self._slot.notify_all()

    def stopped(self, reason: str) -> None:
        self.stops.append(reason)
        log.warning("arm stopped: %s", reason)

    def close(self) -> None:
        """Stop accepting, drop every connection (the arm is held), close the backend."""
        self._closing.set()
        self._listener.close()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        with self._slot:
            sessions = [s for s in [self._active, *self._pending] if s is not None]
        for session in sessions:
            session.drop("the bridge is shutting down")
            session.join()
        self.backend.close()


def _holds(session: Session | None) -> bool:
    return session is not None and session.alive


class Session:
    """One client connection: a reader, a heartbeat sender and at most one motion.

    Only a session whose ``hello`` was accepted (it holds the server's slot) touches
    the arm; before that it answers errors and nothing else.
    """

    def __init__(self, server: BridgeServer, conn: socket.socket, peer: Any) -> None:
        self.server = server
        self.backend = server.backend
        self.conn = conn
        self.peer = peer
        self.decoder = Decoder(server.key)
        self.incoming = SequenceCheck()
        self.outgoing = Counter()
        self.session = b""
        self.greeted = False
        self._send_lock = threading.Lock()
        self._drop_lock = threading.Lock()
        self._dropped = threading.Event()
        self._motion_stop = threading.Event()
        self._motion: threading.Thread | None = None
        self._moving = threading.Event()  # set from the start of a stroke to its reply
        self._reader = threading.Thread(target=self._read_loop, name="bridge-reader", daemon=True)
        self._heartbeat = threading.Thread(
            target=self._heartbeat_loop, name="bridge-heartbeat", daemon=True
        )
        self.connected = self.last_rx = time.monotonic()
        conn.settimeout(server.link_timeout_s)
        with contextlib.suppress(OSError):  # small control messages go out at once
            conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)

    @property
    def alive(self) -> bool:
        """Connected and read: not dropped, and its reader thread runs."""
        return not self._dropped.is_set() and self._reader.is_alive()

    def start(self) -> None:
        self._reader.start()
        self._heartbeat.start()

    def join(self) -> None:
        for thread in (self._reader, self._heartbeat, self._motion):
            if thread is not None and thread.ident is not None:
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
            if not self._reader.is_alive():  # the reader ends every session it leaves
                self.drop("the link's reader stopped")
                return
            if self.greeted:
                self.send({"type": "heartbeat", "busy": self._busy()})

    def _read_loop(self) -> None:
        """Read until the session ends; whatever ends it (an exception included) drops
        the session, which stops the arm."""
        reason = "the reader stopped"
        try:
            reason = self._read()
        except Exception as exc:  # noqa: BLE001 - any failure ends the session, arm held
            log.exception("client %s: internal error", self.peer)
            reason = f"internal error: {type(exc).__name__}: {exc}"
            self._error(None, ProtocolError("internal", "internal error; closing", fatal=True))
        finally:
            self.drop(reason)

    def _read(self) -> str:
        """The reading loop proper; returns why the session ends."""
        if not self.server.wait_slot(LEAVE_GRACE_S):
            self._error(None, ProtocolError("busy", "another client is connected", fatal=True))
            return "refused: another client is connected"
        while not self._dropped.is_set():
            if select.select([self.conn], [], [], 0.05)[0]:
                try:
                    data = self.conn.recv(65536)
                except OSError as exc:
                    return f"link error: {exc}"
                if not data:
                    return "the client closed the connection"
                self.decoder.feed(data)
                why = self._drain()
                if why:
                    return why
            now = time.monotonic()
            if not self.greeted and now - self.connected > self.server.hello_timeout_s:
                timeout = self.server.hello_timeout_s
                text = f"no hello within {timeout:g} s; closing"
                self._error(None, ProtocolError("hello_timeout", text, fatal=True))
                return f"no hello within {timeout:g} s"
            quiet = now - self.last_rx
            if quiet > self.server.link_timeout_s:
                return f"no message from the client for {quiet:.1f} s"
        return "dropped"

    def _drain(self) -> str:
        """Handle every complete message fed so far; why the session ends, or ''."""
        while not self._dropped.is_set():
            try:
                message = self.decoder.next()
            except ProtocolError as exc:
                self._error(None, exc)
                if exc.fatal:
                    return f"{exc.code}: {exc}"
                continue
            if message is None:
                return ""
            self.last_rx = time.monotonic()
            why = self._handle(message)
            self.last_rx = time.monotonic()  # our own handling time is not the client's silence
            if why:
                return why
        return ""

    # ------------------------------------------------------------------ messages
    def _handle(self, message: Message) -> str:
        """Act on one message; why the session ends, or ''."""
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
            return "the client speaks another protocol version" if exc.code == "version" else ""
        assert seq is not None
        if kind == "hello":
            return self._hello(seq, message)
        if kind == "status":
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
            return "the client said bye"
        return ""

    def _hello(self, seq: int, message: Message) -> str:
        if not self.server.claim(self):
            self._error(seq, ProtocolError("busy", "another client is connected", fatal=True))
            return "refused: another client is connected"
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
        return ""

    def _busy(self) -> bool:
        return self._moving.is_set()

    def _stroke(self, seq: int, message: Message) -> None:
        if self._busy() or not self.server.lock.acquire(blocking=False):
            self._error(seq, ProtocolError("busy", "a stroke is still executing"))
            return
        try:
            ok, results, plan = motion.solve(
                self.backend, message["waypoints"], self.server.box, self.server.period_s
            )
        except BaseException:
            self.server.lock.release()
            raise
        reply: dict[str, Any] = {"type": "stroke", "re": seq, "ik": results, "executed": False}
        if not ok or not message["execute"]:
            self.server.lock.release()
            failed = [f"{r['label']}: {r['reason']}" for r in results if not r["ok"]]
            more = f"; and {len(failed) - 3} more" if len(failed) > 3 else ""
            reply.update(ok=ok, reason="; ".join(failed[:3]) + more)
            self.send(reply)
            return
        self._motion_stop.clear()
        self._moving.set()
        thread = threading.Thread(
            target=self._execute, args=(message, plan, reply), name="bridge-motion", daemon=True
        )
        self._motion = thread
        thread.start()

    def _execute(self, message: Message, plan: motion.Plan, reply: dict[str, Any]) -> None:
        started = self.backend.now()
        try:
            why = motion.run(self.backend, plan, self._motion_stop, self._reader.is_alive)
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
        if not self._reader.is_alive():
            self.drop(why)

    def _stop_motion(self) -> bool:
        thread = self._motion
        moving = self._moving.is_set()
        self._motion_stop.set()
        if thread is not None and thread is not threading.current_thread():
            thread.join(timeout=5.0)
        return moving

    def drop(self, reason: str) -> None:
        """End the session: a running stroke is stopped and the arm held, then the slot
        is freed (before the socket closes, so the client may reconnect at once)."""
        with self._drop_lock:
            if self._dropped.is_set():
                return
            self._dropped.set()
        try:
            if self.greeted:
                if self._stop_motion():
                    self.server.stopped("link dropped mid-stroke: " + reason)
                else:
                    self.backend.hold()
        finally:
            self.server.release(self)
            log.warning("client %s: %s", self.peer, reason)
            with contextlib.suppress(OSError):
                self.conn.close()
