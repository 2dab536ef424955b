"""The fake pigpiod against the unmodified pigpio client: protocol, scripts, faults."""

from __future__ import annotations

import socket
import struct
import threading
import time

import pigpio
import pytest
from pigpio_helpers import client

from carbot.drivers.servos import _discard
from carbot.fakes.pigpiod import FakePigpiod

pytestmark = pytest.mark.slow  # real time, processes or the fakes' I/O


@pytest.fixture
def fake():
    with FakePigpiod() as f:
        yield f


@pytest.fixture
def pi(fake):
    pi = client(fake.port)
    yield pi
    pi.stop()


def test_connect_performs_the_notification_handshake(fake, pi):
    # pigpio.pi() opens a second socket and sends BR1 then NOIB on it.
    assert fake.wait_for(lambda: fake.notification_count() == 1 and fake.connection_count() == 2, 1.0)
    pi.stop()  # NC on the notification socket, then both sockets close
    assert fake.wait_for(lambda: fake.connection_count() == 0 and fake.notification_count() == 0, 1.0)


def test_servo_pulses_are_checked_and_recorded(fake, pi):
    pi.set_servo_pulsewidth(18, 1500)
    pi.set_servo_pulsewidth(18, 1500)  # no change, no record
    pi.set_servo_pulsewidth(18, 2500)
    pi.set_servo_pulsewidth(18, 0)
    assert [c.width for c in fake.history(18)] == [1500, 2500, 0]
    for width in (499, 2501, 100000):
        with pytest.raises(pigpio.error, match="pulsewidth not 0 or 500-2500"):
            pi.set_servo_pulsewidth(18, width)
    with pytest.raises(pigpio.error, match="GPIO not 0-31"):
        pi.set_servo_pulsewidth(32, 1500)
    with pytest.raises(pigpio.error, match="not in use for servo"):
        pi.get_servo_pulsewidth(4)
    assert pi.get_servo_pulsewidth(18) == 0
    assert fake.pulse(18) == 0


def test_unknown_commands_get_pigpio_error_code(fake, pi):
    with socket.create_connection(("127.0.0.1", fake.port), timeout=1) as s:
        s.sendall(struct.pack("<4I", 5000, 0, 0, 0))
        cmd, _, _, res = struct.unpack("<3Ii", s.recv(16))
    assert (cmd, res) == (5000, -88)


def test_script_parse_errors_carry_pigpio_codes(pi):
    cases = {
        b"foo 1": "illegal script command",
        b"s 18": "illegal script command",          # missing operand
        b"dcr p10": "illegal script command",       # only p0-p9
        b"tag 1 tag 1": "duplicate tag",
        b"jmp 7": "unresolved tag",
    }
    for text, message in cases.items():
        with pytest.raises(pigpio.error, match=message):
            pi.store_script(text)


def test_script_loop_with_parameters(fake, pi):
    sid = pi.store_script(b"tag 0 dcr p0 jm 1 s 18 p1 mils 10 jmp 0 tag 1 s 18 1500")
    assert fake.wait_for(lambda: pi.script_status(sid)[0] == pigpio.PI_SCRIPT_HALTED, 1.0)
    pi.run_script(sid, [5, 1700])
    assert pi.script_status(sid)[0] == pigpio.PI_SCRIPT_RUNNING
    with pytest.raises(pigpio.error, match="initialising"):  # PI_NOT_HALTED (-62): already running
        pi.run_script(sid, [5, 1700])
    assert fake.wait_for(lambda: pi.script_status(sid)[0] == pigpio.PI_SCRIPT_HALTED, 1.0)
    status, params = pi.script_status(sid)
    assert params[:2] == (-1, 1700)  # p0 counted down past zero
    widths = [c.width for c in fake.history(18)]
    assert widths == [1700, 1500]
    changes = fake.history(18)
    assert 0.045 <= changes[1].t - changes[0].t <= 0.2  # five 10 ms ticks


def test_update_changes_a_running_script(fake, pi):
    sid = pi.store_script(b"tag 0 s 18 p0 mils 10 jmp 0")
    fake.wait_for(lambda: pi.script_status(sid)[0] == pigpio.PI_SCRIPT_HALTED, 1.0)
    pi.run_script(sid, [1600])
    assert fake.wait_for(lambda: fake.pulse(18) == 1600, 1.0)
    pi.update_script(sid, [1650])
    assert fake.wait_for(lambda: fake.pulse(18) == 1650, 1.0)
    pi.stop_script(sid)
    assert fake.wait_for(lambda: pi.script_status(sid)[0] == pigpio.PI_SCRIPT_HALTED, 1.0)
    pi.delete_script(sid)
    with pytest.raises(pigpio.error, match="unknown script id"):
        pi.run_script(sid)


def test_stop_request_waits_for_the_instruction_in_progress(fake, pi):
    # pthScript checks the stop request between instructions only: MILS runs out first.
    sid = pi.store_script(b"s 18 1600 mils 300 s 18 1700")
    fake.wait_for(lambda: pi.script_status(sid)[0] == pigpio.PI_SCRIPT_HALTED, 1.0)
    pi.run_script(sid)
    time.sleep(0.05)
    pi.stop_script(sid)
    time.sleep(0.1)
    assert pi.script_status(sid)[0] == pigpio.PI_SCRIPT_RUNNING  # still in its MILS
    assert fake.wait_for(lambda: pi.script_status(sid)[0] == pigpio.PI_SCRIPT_HALTED, 1.0)
    assert [c.width for c in fake.history(18)] == [1600]  # the last S never ran


def test_arithmetic_and_variables(fake, pi):
    # v0 = p0 + 3; servo at 1000 + 100 * v0 while counting v0 down to zero with JNZ/JZ.
    sid = pi.store_script(b"lda p0 add 3 sta v0 tag 1 lda v0 sub 1 sta v0 jz 2 jmp 1 tag 2 "
                          b"ld v1 1200 s 18 v1 inr v1 cmp 1201 jnz 3 s 18 v1 tag 3")
    fake.wait_for(lambda: pi.script_status(sid)[0] == pigpio.PI_SCRIPT_HALTED, 1.0)
    pi.run_script(sid, [2])
    assert fake.wait_for(lambda: pi.script_status(sid)[0] == pigpio.PI_SCRIPT_HALTED, 1.0)
    # CMP compares A (0 after the countdown), not v1: F = -1201, so JNZ jumps past the second S.
    assert [c.width for c in fake.history(18)] == [1200]


def test_hang_holds_replies_until_resumed(fake, pi):
    fake.hang()
    pi.sl.s.settimeout(0.2)
    start = time.monotonic()
    with pytest.raises(socket.timeout):
        pi.get_current_tick()
    assert time.monotonic() - start < 0.5


def test_refuse_crash_and_restart(fake):
    pi = client(fake.port)
    pi.set_servo_pulsewidth(18, 1600)
    fake.crash()
    assert fake.pulse(18) == 0 and fake.history(18)[-1].width == 0
    with pytest.raises((OSError, struct.error)):  # a closed socket reads b"": a short reply
        pi.get_current_tick()
    dead = pigpio.pi("127.0.0.1", fake.port, show_errors=False)
    assert not dead.connected
    fake.restart()
    again = client(fake.port)
    assert again.get_current_tick() >= 0
    again.stop()
    # Not pi.stop(): with its daemon gone, pigpio's notification thread spins on end-of-stream and
    # closes its socket as soon as stop() clears `go`, so stop()'s NC can hit a closed socket (EBADF).
    _discard(pi)


def test_an_exited_pigpiod_s_scripts_and_held_requests_change_no_pulse(fake):
    pi = client(fake.port)
    sid = pi.store_script(b"tag 0 s 18 1600 mils 20 s 18 1700 mils 20 jmp 0")
    fake.wait_for(lambda: pi.script_status(sid)[0] == pigpio.PI_SCRIPT_HALTED, 1.0)
    pi.run_script(sid)
    assert fake.wait_for(lambda: len(fake.history(18)) >= 3, 1.0)
    held = client(fake.port)
    fake.freeze()  # SIGSTOP
    time.sleep(0.05)  # the script's delay ends: it waits before its next instruction
    short_reply = (OSError, struct.error)
    request = threading.Thread(target=lambda: pytest.raises(short_reply, held.set_servo_pulsewidth, 18, 1500))
    request.start()  # read by the frozen daemon, never answered
    fake.crash()  # SIGTERM's handler: every pulse stops
    fake.resume()  # what close() does too: nothing of the ended run may act now
    request.join(2.0)
    time.sleep(0.1)  # longer than the script's delays
    assert fake.pulse(18) == 0 and fake.history(18)[-1].width == 0
    _discard(pi)
    _discard(held)


def test_refuse_takes_no_more_connections_and_accept_gets_the_port_back_at_once(fake):
    for _ in range(2):
        fake.refuse()
        with pytest.raises(ConnectionRefusedError):
            socket.create_connection(("127.0.0.1", fake.port), timeout=1.0).close()
        fake.accept()  # at once, no connection having come in between
        client(fake.port).stop()


def test_freeze_stops_scripts_but_not_the_pulses(fake, pi):
    sid = pi.store_script(b"tag 0 s 18 1600 mils 20 s 18 1700 mils 20 jmp 0")
    fake.wait_for(lambda: pi.script_status(sid)[0] == pigpio.PI_SCRIPT_HALTED, 1.0)
    pi.run_script(sid)
    assert fake.wait_for(lambda: len(fake.history(18)) >= 3, 1.0)
    fake.freeze()
    time.sleep(0.05)
    frozen = len(fake.history(18))
    time.sleep(0.15)
    assert len(fake.history(18)) == frozen and fake.pulse(18) in (1600, 1700)  # the last pulse goes on
    fake.resume()
    assert fake.wait_for(lambda: len(fake.history(18)) > frozen + 2, 1.0)
