"""The car's side of telemetry on zenoh: publishers, the liveliness token and the command subscriber."""

from __future__ import annotations

import logging
from collections.abc import Callable

from carbot.telemetry import codec
from carbot.telemetry.commands import STAMP_MAX_BYTES, Command, CommandRefused, Throttled, route
from carbot.telemetry.config import TelemetryConfig
from carbot.telemetry.outbox import Outbox
from carbot.telemetry.session import PREFIX, open_session

log = logging.getLogger(__name__)


class ZenohTelemetry:
    """TelemetrySink on zenoh: publish() queues, a worker puts with congestion control DROP."""

    enabled = True

    def __init__(self, config: TelemetryConfig, car: str, on_command: Callable[[Command], None] | None,
                 source: str = "<config>"):
        self._session = open_session(config, source)  # a missing zenoh is a UserError there
        import zenoh  # not at the top: this module is on the path telemetry.enabled switches on

        self._car = car
        self._on_command = on_command
        self._max_bytes = config.commands.max_bytes
        self._refusals = Throttled(log)  # a flood of bad commands must not become a flood of log lines
        # DROP: a congested link loses samples instead of blocking the worker (and with it, the queue).
        self._publishers = {
            topic: self._session.declare_publisher(
                f"{PREFIX}/{car}/{topic}", encoding=zenoh.Encoding(codec.encoding(topic)),
                congestion_control=zenoh.CongestionControl.DROP)
            for topic in codec.TOPICS}
        # token and subscriber are held for the session's life; session.close() undeclares both
        self._token = self._session.liveliness().declare_token(f"{PREFIX}/{car}")
        self._commands = None
        if config.commands.enabled and on_command is not None:
            # Matches carbot/<car>/cmd/x and, by key-expression intersection, carbot/*/cmd/x.
            self._commands = self._session.declare_subscriber(f"{PREFIX}/{car}/cmd/*", self._command)
        self._sequence = dict.fromkeys(codec.TOPICS, 0)  # per key; only the worker thread touches it
        self._outbox = Outbox(self._send, config.queue, name=f"telemetry-{car}")

    @property
    def dropped(self) -> int:
        return self._outbox.dropped

    def publish(self, topic: str, message: dict) -> None:
        self._outbox.put(topic, message)

    def close(self) -> None:
        self._outbox.close()
        # each key's last sequence number: a receiver's count of what it missed ends here
        log.info("telemetry: %d messages sent (last sequence numbers: %s), %d dropped", self._outbox.sent,
                 ", ".join(f"{topic} {n}" for topic, n in self._sequence.items()), self._outbox.dropped)
        self._session.close()  # undeclares the token: monitors see the car leave

    def _send(self, topic: str, payload: bytes) -> None:
        self._sequence[topic] += 1
        self._publishers[topic].put(payload, attachment=codec.sequence(self._sequence[topic]))

    def _command(self, sample) -> None:
        # zenoh's thread, which delivers samples one after another: whatever this costs, every command
        # behind it waits for, a stop too. So only the cheap checks here (commands.route, no params
        # validation), no log line per command, and the handler must only hand over (Service.on_command).
        # Anything raised here would only be printed by zenoh, so nothing is.
        # The ZBytes itself goes in: an oversized payload is refused by its length, never copied.
        key = str(sample.key_expr)
        try:
            attachment = sample.attachment
            if attachment is not None:  # refused by its length, like the payload, before it is copied
                if len(attachment) > STAMP_MAX_BYTES:
                    raise CommandRefused(f"an attachment of {len(attachment)} bytes is not a command stamp")
                attachment = attachment.to_bytes()
            command = route(key, sample.payload, self._car, self._max_bytes, attachment)
        except CommandRefused as exc:
            self._refusals.warning(key, "command on %s refused: %s", key, exc)
            return
        try:
            self._on_command(command)
        except Exception:
            log.exception("command %s: the daemon's handler failed", command.kind)
