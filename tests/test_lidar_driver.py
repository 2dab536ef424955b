"""carbot's lidar driver, on the unmodified rplidar library, against the fake A1M8.

Every scan the driver hands out is checked against what the fake really sent
(`assert_clean`): a scan with one garbled point, or glued across a resync,
fails. Times are sped up 4x on the device; the recovery bounds (good scans
within 2 s of a fault clearing, 'lost' within 0.5 s) are wall-clock behaviour.
"""

from __future__ import annotations

import asyncio
import time
from pathlib import Path

import numpy as np
import pytest
import serial
from lidar_sources import CircleRoom, expected_raw

from carbot.config import ConfigError, load, load_file
from carbot.drivers import lidar as lidar_module
from carbot.drivers.lidar import Lidar, close_device, open_device
from carbot.fakes.rplidar import CMD_SET_PWM, CMD_STOP, SCAN_DESCRIPTOR, ByteCapture, FakeRPLidar, encode_nodes
from carbot.sensors import LidarConfig
from carbot.world import A1M8, WorldScanSource, cast, load_scene

pytestmark = pytest.mark.slow  # real time, processes or the fakes' I/O

SPEEDUP = 4.0
RECOVERY_S = 2.0
LOST_S = 0.5


def fast_config(port="/dev/null", **overrides) -> LidarConfig:
    settings = dict(port=port, read_timeout_s=0.1, start_timeout_s=0.5, stall_s=0.3, lost_s=0.45,
                    backoff_min_s=0.05, backoff_max_s=0.5, reset_wait_s=0.2)
    return LidarConfig(**{**settings, **overrides})


@pytest.fixture
def fake(tmp_path):
    # A stable link, as udev gives a real adapter, so unplugging and replugging keeps the path.
    with FakeRPLidar(CircleRoom(), speedup=SPEEDUP, link=tmp_path / "rplidar", boot_s=0.5) as device:
        yield device


def assert_clean(scan, fake, config):
    """The scan is one revolution as the fake sent it, converted per docs/design.md §1, less at most the
    odd node the fake made impossible (as real units do, `glitch_rate`)."""
    assert np.all(np.isfinite(scan.angle)) and np.all(np.isfinite(scan.distance))
    assert np.all((scan.angle >= -np.pi) & (scan.angle < np.pi))
    assert np.all((scan.distance >= config.range_min) & (scan.distance <= config.range_max))
    assert all(0 <= a < 360 for _, a, _ in scan.raw)
    assert any(is_most_of(scan.raw, expected_raw(sent)) for sent in fake.sent_revolutions()), \
        "not a revolution the fake sent"


def is_most_of(raw, sent, missing=2):
    """raw is sent, in sent's order, with at most `missing` samples left out."""
    kept = iter(sent)
    return len(sent) - missing <= len(raw) <= len(sent) and all(any(s == r for s in kept) for r in raw)


async def collect(lidar, fake, config, scans):
    while True:
        scan = await lidar.next_scan()
        assert_clean(scan, fake, config)
        scans.append(scan)


async def recovers(lidar, fake, config, inject, clear, hold_s=0.3):
    """Inject a fault, hold it, clear it: good scans must come back within RECOVERY_S of the clearing."""
    await asyncio.wait_for(lidar.wait_state("ok"), 3.0)
    scans = []
    checker = asyncio.create_task(collect(lidar, fake, config, scans))
    inject()
    await asyncio.sleep(hold_s)
    cleared = lidar.clock()
    clear()
    try:
        while not (scans and scans[-1].start >= cleared):
            if checker.done():
                checker.result()  # re-raises what assert_clean found
            if lidar.clock() - cleared > RECOVERY_S:
                pytest.fail(f"no good scan within {RECOVERY_S} s of the fault clearing (faults: {lidar.faults})")
            await asyncio.sleep(0.01)
    finally:
        checker.cancel()
    return scans


async def test_scans_are_the_revolutions_the_fake_sent(fake):
    config = fast_config(fake.port)
    async with Lidar(config) as lidar:
        for _ in range(10):
            assert_clean(await asyncio.wait_for(lidar.next_scan(), 3.0), fake, config)
        assert lidar.state == "ok" and not lidar.faults
        assert lidar.info["model"] == 24 and lidar.info["firmware"] == (1, 29)


async def test_scan_times_and_body_frame(fake):
    config = fast_config(fake.port, mount_yaw=0.5)
    async with Lidar(config) as lidar:
        first = await asyncio.wait_for(lidar.next_scan(), 3.0)
        second = await asyncio.wait_for(lidar.next_scan(), 3.0)
    assert first.start < first.end <= second.start < second.end
    # A revolution of 312 samples at 2000/s, sped up 4x, lasts 39 ms (loose bounds: scheduling jitter).
    assert 0.02 < second.end - second.start < 0.2
    # Clockwise device degrees -> counter-clockwise body radians, offset by mount_yaw.
    _, device_deg, _ = second.raw[10]
    assert second.angle[10] == pytest.approx(0.5 - np.radians(device_deg))
    assert second.distance[10] == pytest.approx(2.0)


async def test_matches_the_worlds_ground_truth_within_the_noise_model(tmp_path):
    scene = load_scene("lab6x5")
    sensor = A1M8()
    with FakeRPLidar(WorldScanSource(scene, "a", sensor, seed=3), speedup=SPEEDUP) as fake:
        config = fast_config(fake.port, mount_yaw=sensor.config.mount_yaw)
        errors = []
        async with Lidar(config) as lidar:
            for _ in range(5):
                scan = await asyncio.wait_for(lidar.next_scan(), 3.0)
                assert_clean(scan, fake, config)
                # Ground truth: the noise-free range along each reported direction, from the world's ray caster.
                pose = scene.pose("a")
                truth = cast((pose.x, pose.y), pose.yaw + scan.angle, scene.obstacles("a"))
                errors.append((scan.distance - truth) / np.maximum(truth, 1.5) / sensor.config.far_noise)
    errors = np.concatenate(errors)
    # In units of the model's sigma (1 % of the distance beyond 1.5 m; it is far smaller nearer):
    # the bulk within a few sigma; the outliers are the model's mixed returns at edges and its angular jitter.
    assert np.median(np.abs(errors)) < 1.0
    assert np.mean(np.abs(errors) < 3.0) > 0.9


async def discarded(lidar, why, within=2.5):
    """Wait until the driver has reported discarding something for a reason containing `why`."""
    deadline = time.monotonic() + within
    while not any(why in reason for reason in lidar.discarded):
        assert time.monotonic() < deadline, f"nothing discarded for {why!r}: {lidar.discarded}"
        await asyncio.sleep(0.05)


@pytest.mark.parametrize("inject", [lambda fake: fake.garbage(7), lambda fake: fake.drop(3)],
                         ids=["garbage", "dropped-bytes"])
async def test_a_slipped_stream_resyncs_without_resetting_the_link(fake, inject):
    config = fast_config(fake.port)
    async with Lidar(config) as lidar:
        await recovers(lidar, fake, config, lambda: inject(fake), lambda: None)
        await discarded(lidar, "resync")
        assert not lidar.faults


# Well-formed nodes that pass rplidar's checks but no device sends in that place.
NODE_AT_400_DEG = bytes.fromhex("3e01c8a00f")  # quality 15, 400°, 1000 mm
NODES_AT_100_AND_300_DEG = bytes.fromhex("3e0132a00f" "3e0196a00f")  # wherever they land, one is far from its place


@pytest.mark.parametrize("nodes, why", [(NODE_AT_400_DEG, "not below 360"),
                                        (NODES_AT_100_AND_300_DEG, "far from its place")],
                         ids=["beyond-360", "out-of-place"])
async def test_an_impossible_node_costs_that_node_only(fake, nodes, why):
    config = fast_config(fake.port)
    async with Lidar(config) as lidar:
        await recovers(lidar, fake, config, lambda: fake.insert(nodes), lambda: None)
        await discarded(lidar, why)
        # Not the node's doing: at 4x speed the pty's 4095 bytes fill in 87 ms, and a loaded machine's
        # scheduler has kept the reader from them that long (twice in CI). The driver then resyncs, as it must.
        assert not [fault for fault in lidar.faults if not fault.endswith("the reader fell behind")], lidar.faults
        assert not any("rejected" in reason for reason in lidar.discarded)


async def test_recovers_from_a_stall(fake):
    config = fast_config(fake.port)
    async with Lidar(config) as lidar:
        await recovers(lidar, fake, config, fake.stall, lambda: fake.stall(False), hold_s=1.0)
        assert any("no data" in f for f in lidar.faults)


async def test_recovers_from_a_stopped_motor(fake):
    config = fast_config(fake.port)
    async with Lidar(config) as lidar:
        await recovers(lidar, fake, config, lambda: fake.set_motor(False), lambda: fake.set_motor(True), hold_s=1.0)


async def test_recovers_from_unplugging(fake):
    config = fast_config(fake.port)
    async with Lidar(config) as lidar:
        await recovers(lidar, fake, config, fake.disconnect, fake.reconnect, hold_s=1.5)


async def test_recovers_from_a_health_error(fake):
    config = fast_config(fake.port)
    async with Lidar(config) as lidar:
        await recovers(lidar, fake, config, lambda: fake.set_health(2, 0x0102), lambda: fake.set_health(0), hold_s=1.0)
        # The code as the device sent it, not the library's byte-swapped 0x0201 = 513.
        assert any("Error code: 258" in f for f in lidar.faults), lidar.faults


async def test_recovers_from_a_backlog(fake):
    """A slow consumer finds seconds of old nodes queued, with what overflowed lost mid-node."""
    config = fast_config(fake.port)
    async with Lidar(config) as lidar:
        await recovers(lidar, fake, config, lambda: fake.backlog(8.0), lambda: None)
        assert lidar.faults


async def test_recovers_as_fast_after_a_long_run(fake):
    """Scan numbers go on across a reset, so the scans after it are new to the consumer."""
    config = fast_config(fake.port)
    async with Lidar(config) as lidar:
        for _ in range(60):
            before = await asyncio.wait_for(lidar.next_scan(), 3.0)
        scans = await recovers(lidar, fake, config, fake.stall, lambda: fake.stall(False), hold_s=1.0)
        assert lidar.faults and scans[-1].seq > before.seq


async def test_a_slow_consumer_gets_the_newest_scan(fake):
    config = fast_config(fake.port)
    async with Lidar(config) as lidar:
        first = await asyncio.wait_for(lidar.next_scan(), 3.0)
        await asyncio.sleep(0.5)  # busy elsewhere for ~10 revolutions
        asked = lidar.clock()
        newest = await lidar.next_scan()  # at once: the newest waiting scan, not the next in line
        assert newest.seq > first.seq + 5
        assert newest is lidar.latest and asked - newest.end < 0.1


async def test_a_scan_that_started_after_a_moment(fake):
    config = fast_config(fake.port)
    async with Lidar(config) as lidar:
        await asyncio.wait_for(lidar.next_scan(), 3.0)
        rest = lidar.clock()
        scan = await asyncio.wait_for(lidar.next_scan(started_after=rest), 3.0)
        assert scan.start >= rest


async def test_nodes_but_never_a_whole_revolution_is_a_stall():
    n = 2000
    no_start_flags = encode_nodes(np.full(n, 15), np.arange(n) % 360 + 0.5, np.full(n, 1000.0), np.zeros(n))
    with FakeRPLidar(ByteCapture(SCAN_DESCRIPTOR + no_start_flags * 5), speedup=SPEEDUP) as fake:
        async with Lidar(fast_config(fake.port)) as lidar:
            await asyncio.wait_for(lidar.wait_state("lost"), 1.0)
            await asyncio.sleep(0.6)  # start_timeout_s: the first revolution may take this long
            assert any("no complete revolution" in f for f in lidar.faults), lidar.faults
            assert lidar.latest is None


@pytest.mark.parametrize("fault", ["disconnect", "stall"])
async def test_a_lost_lidar_is_reported_within_half_a_second(fake, fault):
    config = fast_config(fake.port)
    async with Lidar(config) as lidar:
        await asyncio.wait_for(lidar.wait_state("ok"), 3.0)
        getattr(fake, fault)()
        t0 = time.monotonic()
        await asyncio.wait_for(lidar.wait_state("lost"), LOST_S + 0.25)  # slack for a loaded machine
        assert time.monotonic() - t0 <= LOST_S + 0.25


async def test_starts_cleanly_after_an_unclean_exit(fake):
    # A previous client started a scan and died without a STOP: the device streams on.
    with serial.Serial(fake.port) as previous:
        previous.write(b"\xa5\x20")
        assert len(previous.read(7 + 50)) == 57
    config = fast_config(fake.port)
    async with Lidar(config) as lidar:
        assert_clean(await asyncio.wait_for(lidar.next_scan(), 3.0), fake, config)
        assert not lidar.faults  # STOP and a flush at connect: no "Incorrect descriptor starting bytes"


async def test_shutdown_stops_scanning_and_motor_and_closes_the_port(fake):
    config = fast_config(fake.port)
    async with Lidar(config) as lidar:
        await asyncio.wait_for(lidar.next_scan(), 3.0)
        serial_port = lidar._device._serial
        since = len(fake.commands)
    assert not serial_port.is_open
    time.sleep(0.05)  # the fake's next tick reads what was sent
    sent = [(c, p) for _, c, p in fake.commands[since:]]
    assert (CMD_STOP, b"") in sent and (CMD_SET_PWM, b"\x00\x00") in sent
    assert not fake.scanning


@pytest.mark.filterwarnings("error::pytest.PytestUnhandledThreadExceptionWarning")  # the reader must not crash
async def test_shutdown_while_the_lidar_is_gone_does_not_hang(fake):
    config = fast_config(fake.port)
    async with Lidar(config) as lidar:
        await asyncio.wait_for(lidar.next_scan(), 3.0)
        fake.disconnect()
        await asyncio.wait_for(lidar.wait_state("lost"), 1.0)
    # leaving the block returned: closing a dead port did not hang


async def test_no_port_at_all_is_lost_not_an_exception(tmp_path):
    config = fast_config(str(tmp_path / "nothing"))
    async with Lidar(config) as lidar:
        assert await asyncio.wait_for(lidar.wait_state("lost"), 1.0) == "lost"
        await asyncio.sleep(0.3)
        assert any("Failed to connect" in f for f in lidar.faults)


def test_a_pty_without_dtr_is_tolerated_and_logged_once(fake, caplog, monkeypatch):
    monkeypatch.setattr(lidar_module, "_dtr_logged", False)
    for _ in range(3):
        device = open_device(fast_config(fake.port))
        device.start_motor()  # sets DTR: an ioctl a pty refuses
        close_device(device)
    assert caplog.text.count("no DTR line") == 1


def test_the_example_config_is_the_defaults():
    example = Path(lidar_module.__file__).parents[1] / "data" / "lidar.yaml"
    assert load_file(LidarConfig, example) == LidarConfig()


def test_config_from_yaml_mapping():
    config = load(LidarConfig, {"port": "/dev/rplidar", "mount_yaw": 3.14159})
    assert config.port == "/dev/rplidar" and config.baudrate == 115200
    with pytest.raises(ConfigError, match="range_min"):
        load(LidarConfig, {"range_min": 13.0})
    with pytest.raises(ConfigError, match="read_timeout_s"):
        load(LidarConfig, {"read_timeout_s": 0})
