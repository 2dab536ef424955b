"""The browser monitor's server: the page, the fleet as JSON, and e-stop/resume when commands are on.

    GET  /                       the page (static/index.html, plain JS, no build)
    GET  /api/fleet              Fleet.snapshot() plus {"commands": bool}
    POST /api/cmd/<car>/<kind>   stop or resume one car, or every car with <car> = *

Bound to localhost. A POST must carry the header `X-Carbot: 1`: a web page
from elsewhere cannot add it without a CORS preflight this server never
grants, so another site open in the browser cannot command the cars.
"""

from __future__ import annotations

import json
import logging
import math
import re
import time
from collections.abc import Callable
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib import resources
from typing import Any

from carbot.monitor.fleet import Fleet

log = logging.getLogger(__name__)

COMMAND_PATH = re.compile(r"/api/cmd/([A-Za-z0-9_.-]+|\*)/(stop|resume)")
Commander = Callable[[str, str], None]  # (car or "*", kind): puts carbot/<car>/cmd/<kind>


def serve(fleet: Fleet, port: int, command: Commander | None, host: str = "127.0.0.1") -> ThreadingHTTPServer:
    """A server ready for serve_forever(); port 0 picks a free one (server.server_address)."""
    page = resources.files("carbot.monitor").joinpath("static/index.html").read_bytes()

    class Handler(BaseHTTPRequestHandler):
        def do_GET(self) -> None:
            if self.path == "/":
                self._reply(200, page, "text/html; charset=utf-8")
            elif self.path == "/api/fleet":
                body = {**fleet.snapshot(time.monotonic()), "commands": command is not None}
                self._reply(200, json.dumps(_finite(body), allow_nan=False).encode(), "application/json")
            else:
                self._reply(404, b"not found\n", "text/plain")

        def do_POST(self) -> None:
            match = COMMAND_PATH.fullmatch(self.path)
            if not match:
                self._reply(404, b"not found\n", "text/plain")
            elif command is None:
                self._reply(403, b"commands are off (commands.enabled with auth in --config)\n", "text/plain")
            elif self.headers.get("X-Carbot") != "1":
                self._reply(403, b"missing X-Carbot header\n", "text/plain")
            else:
                car, kind = match.groups()
                command(car, kind)
                log.info("sent %s to %s", kind, car)
                self._reply(200, b'{"sent": true}', "application/json")

        def _reply(self, status: int, body: bytes, content_type: str) -> None:
            self.send_response(status)
            self.send_header("Content-Type", content_type)
            self.send_header("Content-Length", str(len(body)))
            self.send_header("Cache-Control", "no-store")
            self.end_headers()
            self.wfile.write(body)

        def log_message(self, format: str, *args: Any) -> None:  # one line per poll would flood the terminal
            log.debug(format, *args)

    return ThreadingHTTPServer((host, port), Handler)


def _finite(value: Any) -> Any:
    """NaN and infinity (possible in float32 arrays) as null: JSON has neither, and JSON.parse would fail."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    return value
