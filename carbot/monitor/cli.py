"""`carbot monitor`: every car on the network, in a browser page on localhost or (`--text`) a terminal table.

The page is served on http://127.0.0.1:PORT/ (carbot.monitor.web). The text
table redraws in place on a terminal; piped or over a log, it is printed
whole each interval. `--foxglove` serves the swarm to the Foxglove app as
well, on ws://127.0.0.1:FOXGLOVE_PORT (carbot.monitor.foxglove_live).
"""

from __future__ import annotations

import argparse
import sys
import threading
import time

from carbot import extras
from carbot.errors import UserError
from carbot.telemetry import laptop

CLEAR = "\x1b[H\x1b[2J"


def register(sub) -> None:
    p = sub.add_parser("monitor", help="watch every car's telemetry live (zenoh), in a browser or a terminal",
                       description="Discover cars by their liveliness tokens and show their scan, view, state, "
                                   "target, cost D, speed and health.")
    p.add_argument("--text", action="store_true", help="a text table in the terminal instead of the browser page")
    p.add_argument("--port", type=int, default=8765, help="the page's port on 127.0.0.1 (8765; 0: any free one)")
    p.add_argument("--interval", type=float, default=1.0, metavar="S", help="seconds between text refreshes (1)")
    p.add_argument("--duration", type=float, metavar="S", help="stop after this many seconds (default: until ^C)")
    p.add_argument("--foxglove", action="store_true",
                   help="also serve the swarm live to the Foxglove app (foxglove-sdk's WebSocket server)")
    p.add_argument("--foxglove-port", type=int, default=8766, metavar="PORT",
                   help="the Foxglove server's port on 127.0.0.1 (8766; 0: any free one)")
    laptop.add_arguments(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    if args.interval <= 0:
        raise UserError("--interval must be above 0")
    extras.require("jsonschema", "carbot monitor")
    extras.require("zenoh", "carbot monitor")
    if args.foxglove:
        extras.require("foxglove", "carbot monitor --foxglove")
    from carbot.monitor.fleet import Fleet
    from carbot.telemetry.commands import CommandSender
    from carbot.telemetry.session import open_session, sequence_of

    config, source = laptop.config_from(args)
    fleet = Fleet()
    bridge = _foxglove(args.foxglove_port) if args.foxglove else None
    session = open_session(config, source)
    import zenoh  # present: open_session succeeded

    def sample(s) -> None:
        key, payload = str(s.key_expr), s.payload.to_bytes()
        fleet.sample(key, payload, time.monotonic(), sequence_of(s))
        if bridge is not None:
            bridge.sample(key, payload)

    try:
        session.liveliness().declare_subscriber(
            "carbot/*", lambda s: fleet.liveliness(str(s.key_expr), s.kind == zenoh.SampleKind.PUT), history=True)
        session.declare_subscriber("carbot/*/*", sample)
        end = None if args.duration is None else time.monotonic() + args.duration
        if args.text:
            _text(fleet, args.interval, end)
        else:
            # the laptop sends only when its own config allows commands (which requires auth)
            # stamped: a car takes a resume only with a sequence number newer than the sender's last
            commander = CommandSender(session, "monitor").put if config.commands.enabled else None
            _web(fleet, args.port, commander, end)
    finally:
        session.close()
        if bridge is not None:
            bridge.close()
    return 0


def _foxglove(port: int):
    from carbot.monitor.foxglove_live import FoxgloveBridge

    try:
        bridge = FoxgloveBridge(port)
    except Exception as exc:  # noqa: BLE001 (the SDK raises its own errors for a port it cannot bind)
        raise UserError(f"cannot serve Foxglove on 127.0.0.1:{port} ({exc}); try --foxglove-port") from None
    from carbot.shipped import foxglove_layout_path

    print(f"carbot monitor: Foxglove on ws://127.0.0.1:{bridge.port} (the app's layout: {foxglove_layout_path()})",
          flush=True)
    return bridge


def _text(fleet, interval: float, end: float | None) -> None:
    from carbot.monitor.fleet import table

    redraw = sys.stdout.isatty()
    while end is None or time.monotonic() < end:
        time.sleep(interval if end is None else max(0.0, min(interval, end - time.monotonic())))
        text = table(fleet.rows(time.monotonic()))
        print(CLEAR + text if redraw else text + "\n", flush=True)


def _web(fleet, port: int, commander, end: float | None) -> None:
    from carbot.monitor.web import serve

    try:
        server = serve(fleet, port, commander)
    except OSError as exc:
        raise UserError(f"cannot serve on 127.0.0.1:{port} ({exc.strerror or exc}); try --port") from None
    thread = threading.Thread(target=server.serve_forever, name="monitor-http", daemon=True)
    thread.start()
    print(f"carbot monitor: http://127.0.0.1:{server.server_address[1]}/"
          + (" (e-stop enabled)" if commander else ""), flush=True)
    try:
        while end is None or time.monotonic() < end:
            time.sleep(0.2)
    finally:
        server.shutdown()
        server.server_close()
