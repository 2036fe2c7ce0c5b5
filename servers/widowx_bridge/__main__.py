"""``python3 -m widowx_bridge``: start the bridge (run it from servers/)."""

from __future__ import annotations

import argparse
import logging
import math
import os
import signal
import sys
from typing import Any

from .motion import DEFAULT_BOX, Box
from .protocol import DEFAULT_PORT, TOKEN_ENV, check_bind, clean_token
from .server import BridgeServer


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog="widowx_bridge", description="Move a WidowX-250s for dough_framework over TCP."
    )
    parser.add_argument("--backend", choices=("interbotix", "sim"), default="interbotix")
    parser.add_argument("--host", default="127.0.0.1", help="interface to bind (default loopback)")
    parser.add_argument("--port", type=int, default=DEFAULT_PORT, help="0 picks a free port")
    parser.add_argument(
        "--token-file",
        help=f"file holding the shared secret (else ${TOKEN_ENV}); required off loopback",
    )
    parser.add_argument("--robot-model", default="wx250s")
    parser.add_argument("--heartbeat-s", type=float, default=0.2)
    parser.add_argument("--link-timeout-s", type=float, default=1.0)
    parser.add_argument(
        "--hello-timeout-s",
        type=float,
        default=2.0,
        help="a connection that has not said hello by then is closed",
    )
    parser.add_argument("--period-s", type=float, default=0.05, help="set-point period")
    parser.add_argument(
        "--box",
        type=float,
        nargs=6,
        metavar=("XMIN", "XMAX", "YMIN", "YMAX", "ZMIN", "ZMAX"),
        default=DEFAULT_BOX.as_list(),
        help="the bridge's own workspace box in metres (base frame)",
    )
    parser.add_argument(
        "--time-scale", type=float, default=1.0, help="sim: wall seconds per arm second"
    )
    parser.add_argument("--seed", type=int, default=0, help="sim: seed of the simulated rig")
    parser.add_argument("--material", default="play_doh", help="sim: material preset")
    return parser.parse_args(argv)


def read_token(path: str | None) -> str | None:
    """The token of ``path`` or else of the environment, stripped (None when empty)."""
    if path:
        with open(path, encoding="utf-8") as handle:
            return clean_token(handle.read())
    return clean_token(os.environ.get(TOKEN_ENV))


def make_backend(args: argparse.Namespace) -> Any:
    if args.backend == "sim":
        from .backend_sim import SimBackend, default_world

        return SimBackend(default_world(args.seed, args.material), time_scale=args.time_scale)
    from .backend_interbotix import InterbotixBackend

    return InterbotixBackend(robot_model=args.robot_model)


def main(argv: list[str] | None = None) -> int:
    logging.basicConfig(level=logging.INFO, format="widowx_bridge: %(message)s")
    args = parse_args(argv)
    b = args.box
    try:
        if not (math.isfinite(args.time_scale) and args.time_scale >= 0):
            raise ValueError(f"--time-scale {args.time_scale} must be a finite number >= 0")
        box = Box((b[0], b[2], b[4]), (b[1], b[3], b[5]))
        token = read_token(args.token_file)
        check_bind(args.host, token)
        backend = make_backend(args)
    except Exception as exc:  # noqa: BLE001 - any failure to start is reported in one line
        print(f"widowx_bridge: error: {exc}", file=sys.stderr)
        return 2
    try:
        server = BridgeServer(
            backend,
            host=args.host,
            port=args.port,
            token=token,
            heartbeat_s=args.heartbeat_s,
            link_timeout_s=args.link_timeout_s,
            hello_timeout_s=args.hello_timeout_s,
            box=box,
            period_s=args.period_s,
        )
    except (ValueError, OSError) as exc:
        backend.close()
        print(f"widowx_bridge: error: {exc}", file=sys.stderr)
        return 2
    host, port = server.address
    print(f"widowx_bridge: listening on {host}:{port} (backend {args.backend})", flush=True)

    def shutdown(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, shutdown)
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        server.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
