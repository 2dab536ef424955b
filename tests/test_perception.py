"""Perception on known scenes, bad scans, and its invariants."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from carbot.angles import wrap
from carbot.perception import STATUSES, PerceptionConfig, perceive
from carbot.perception.scan import prepare
from carbot.perception.segment import segment
from carbot.sim.perception import SENSING_CAR, seen_scene
from carbot.world import A1M8, A1M8Config, Scene, ground_truth, load_scene


def scan_of(scene, car="a", seed=0, sensor=None):
    sensor = sensor or A1M8()
    raw = sensor.revolution(scene, car, np.random.default_rng(seed))
    angle, distance = sensor.config.body_frame(raw.angle_deg, raw.distance_mm)
    return angle, distance, raw.quality


def near_the_column(scene, car="a"):
    """The scene with `car` 1.3 m from the column, where one scan measures it exactly enough to tell
    it from any look-alike (further off, a scan alone tells north only where the other corners
    show empty: `column.choose`)."""
    scene.set_pose(car, (4.5, 3.6, scene.pose(car).yaw))
    return scene


def matched(result, truth, car_names, tolerance):
    found = np.array([[n.x, n.y] for n in result.neighbours]).reshape(-1, 2)
    for name in car_names:
        gaps = np.hypot(*(found - truth.neighbours[name]).T)
        assert len(gaps) and gaps.min() < tolerance, f"{name} not found within {tolerance} m"


@pytest.mark.parametrize("name", ["lab6x5", "room10x8", "small4x4"])
def test_the_lab_scenes_give_heading_column_and_the_visible_cars(name):
    scene = load_scene(name)
    truth = ground_truth(scene, "a")
    for seed in range(3):
        # Cars hide corners here: alone a scan may not tell north (never wrongly); with the heading
        # tracked so far (2° off, as odometry leaves it) it does.
        alone = perceive(*scan_of(scene, seed=seed))
        assert alone.status in ("ok", "walls_ambiguous")
        assert not alone.ok or abs(math.degrees(wrap(alone.heading - truth.heading))) < 1.0
        result = perceive(*scan_of(scene, seed=seed), heading_hint=truth.heading + math.radians(2.0))
        assert result.status == "ok"
        assert abs(math.degrees(wrap(result.heading - truth.heading))) < 1.0
        # The column stands up to 5.7 m away here: a few returns with 1 % distance noise each.
        np.testing.assert_allclose(result.column, truth.column, atol=0.1)
        matched(result, truth, [n for n in truth.visible_neighbours(0.5)
                                if np.hypot(*truth.neighbours[n]) < 6.0], tolerance=0.1)
        assert {w.side for w in result.walls} >= {"north", "east"}


def test_a_car_facing_anywhere_gets_its_heading():
    scene = near_the_column(load_scene("lab6x5"))
    for yaw in np.linspace(-math.pi, math.pi, 13)[:-1]:
        scene.set_pose("a", (4.5, 3.6, yaw))
        result = perceive(*scan_of(scene))
        assert result.ok and abs(math.degrees(wrap(result.heading - yaw))) < 1.0


def test_a_mounting_yaw_is_taken_out_at_the_edge():
    scene = near_the_column(load_scene("lab6x5"))
    sensor = A1M8(A1M8Config(mount_yaw=math.pi / 2))
    result = perceive(*scan_of(scene, sensor=sensor))
    assert result.ok and abs(math.degrees(wrap(result.heading - 0.0))) < 1.0


def test_the_column_hidden_is_no_heading():
    scene = Scene.from_dict({"room": {"size": [6.0, 5.0]}, "cars": [{"name": "a", "pose": [2.0, 2.0, 0.3]}],
                             "boxes": [{"centre": [4.6, 3.8], "size": [0.8, 0.2], "yaw": -0.8}]})
    assert ground_truth(scene, "a").column_visible == 0.0
    result = perceive(*scan_of(scene))
    assert result.status == "no_column" and result.heading is None and result.neighbours == ()


@pytest.mark.parametrize("shift", [0.0, 0.03, 0.06])
def test_with_the_column_partly_hidden_the_heading_so_far_and_the_walls_bridge_it(shift):
    # A crate 3.2 m off covers half the column or more (truth: 36-46 % of it shows): alone, the scan
    # gives no heading; with the heading tracked so far (2° off) the walls give it, the column
    # marked not seen. The part that shows is the column's, not a sight past it.
    crate = (4.6 - 0.581 * shift, 3.86 + 0.814 * shift)
    scene = Scene.from_dict({"room": {"size": [6.0, 5.0]}, "cars": [{"name": "a", "pose": [2.0, 2.0, 0.3]}],
                             "boxes": [{"centre": list(crate), "size": [0.2, 0.2], "yaw": 0.62}]})
    assert 0.3 < ground_truth(scene, "a").column_visible < 0.5
    hidden = [seed for seed in range(5) if perceive(*scan_of(scene, seed=seed)).status == "no_column"]
    assert hidden
    for seed in hidden:
        result = perceive(*scan_of(scene, seed=seed), heading_hint=0.3 + math.radians(2.0))
        assert result.ok and not result.column_seen
        assert abs(math.degrees(wrap(result.heading - 0.3))) < 1.0


def test_a_heading_hint_that_puts_the_column_where_the_scan_sees_the_corner_empty_is_refused():
    scene = Scene.from_dict({"room": {"size": [6.0, 5.0]}, "cars": [{"name": "a", "pose": [2.0, 2.0, 0.3]}],
                             "boxes": [{"centre": [4.6, 3.8], "size": [0.8, 0.2], "yaw": -0.8}]})  # hides it
    assert perceive(*scan_of(scene), heading_hint=0.3).ok
    # A quarter turn off either way: the walls would put the column in a corner that shows empty.
    for wrong in (0.3 + math.pi / 2, 0.3 - math.pi / 2):
        assert perceive(*scan_of(scene), heading_hint=wrong).status == "no_column"


def test_a_far_column_that_returns_nothing_is_placed_by_a_trusted_heading_only():
    # 9 m off, where a scan often has no sample within the column's silhouette: here none at all.
    scene = Scene.from_dict({"room": {"size": [10.0, 8.0]}, "cars": [{"name": "a", "pose": [1.5, 1.0, 0.3]}]})
    truth = ground_truth(scene, "a")
    column = np.arctan2(truth.column[1], truth.column[0]) - truth.heading  # body frame
    hint = truth.heading + math.radians(2.0)
    for seed in range(3):
        angle, distance, quality = scan_of(scene, seed=seed)
        towards = np.abs(wrap(angle - column)) < math.radians(3.0)
        scan = angle, np.where(towards, 0.0, distance), np.where(towards, 0, quality)
        assert not perceive(*scan).ok
        assert perceive(*scan, heading_hint=hint).status == "no_column"  # nothing tells the hint right
        result = perceive(*scan, heading_hint=hint, hint_trusted=True)
        assert result.ok and not result.column_seen
        assert abs(math.degrees(wrap(result.heading - truth.heading))) < 1.0
        np.testing.assert_allclose(result.column, truth.column, atol=0.15)
        # Trusted or not, a hint whose column's place the scan sees past is refused.
        for wrong in (hint + math.pi / 2, hint - math.pi / 2):
            assert perceive(*scan, heading_hint=wrong, hint_trusted=True).status == "no_column"


def test_a_heading_hint_off_the_walls_is_told_apart_from_a_column_not_seen():
    scene = Scene.from_dict({"room": {"size": [6.0, 5.0]}, "cars": [{"name": "a", "pose": [2.0, 2.0, 0.3]}],
                             "boxes": [{"centre": [4.6, 3.8], "size": [0.8, 0.2], "yaw": -0.8}]})  # hides it
    for off in (0.15, -0.2, 0.5):  # beyond the 0.1 rad a tracked heading may be off the walls
        assert perceive(*scan_of(scene), heading_hint=0.3 + off).status == "hint_off"
    assert perceive(*scan_of(scene), heading_hint=0.3 + 0.05).ok


def test_with_the_column_hidden_and_no_heading_yet_the_three_corners_seen_empty_tell_north():
    scene = Scene.from_dict({"room": {"size": [6.0, 5.0]}, "cars": [{"name": "a", "pose": [2.0, 2.0, 0.3]}],
                             "boxes": [{"centre": [4.6, 3.8], "size": [0.8, 0.2], "yaw": -0.8}]})  # hides it
    for seed in range(3):
        scan = scan_of(scene, seed=seed)
        assert perceive(*scan).status == "no_column"  # one scan alone does not claim it
        result = perceive(*scan, by_corners=True)
        assert result.ok and not result.column_seen
        assert abs(math.degrees(wrap(result.heading - 0.3))) < 1.0


def test_with_a_second_corner_hidden_too_the_corners_do_not_tell_north():
    # A crate across the south-west corner as well: two corners may hold the column.
    scene = Scene.from_dict({"room": {"size": [6.0, 5.0]}, "cars": [{"name": "a", "pose": [2.0, 2.0, 0.3]}],
                             "boxes": [{"centre": [4.6, 3.8], "size": [0.8, 0.2], "yaw": -0.8},
                                       {"centre": [1.0, 1.1], "size": [0.8, 0.2], "yaw": -0.8}]})
    for seed in range(3):
        assert perceive(*scan_of(scene, seed=seed), by_corners=True).status == "no_column"


def test_a_car_side_on_where_the_column_would_be_in_another_corner_is_not_the_column():
    # Car b stands 0.5 m from the east and the south wall, its 0.45 m side turned to the lidar: where
    # the column would be if east were north. Its returns fit the square's tolerances, its length does not.
    scene = Scene.from_dict({"room": {"size": [6.0, 5.0]},
                             "cars": [{"name": "a", "pose": [5.5, 2.5, 0.3]}, {"name": "b", "pose": [5.5, 0.5, 0.0]}]})
    truth = ground_truth(scene, "a")
    alone = [perceive(*scan_of(scene, seed=seed)) for seed in range(20)]
    results = [perceive(*scan_of(scene, seed=seed), heading_hint=truth.heading + math.radians(2.0))
               for seed in range(20)]
    # Never the car for the column: alone (its corner could hold the column hidden behind it: no
    # heading), nor with a heading tracked a quarter turn off, which points to its corner; the column
    # itself found in most scans with the heading tracked so far (a noisy draw of its few returns at
    # the real A1's 1.15° can leave it unfound, which is safe: no heading).
    wrong = [perceive(*scan_of(scene, seed=seed), heading_hint=truth.heading - math.pi / 2) for seed in range(20)]
    for result in alone + results:
        assert not result.ok or abs(math.degrees(wrap(result.heading - truth.heading))) < 1.0
    assert not any(result.ok for result in wrong)
    assert sum(result.ok for result in results) >= 17


@pytest.mark.parametrize("angle, distance, quality, status", [
    ([], [], [], "too_few_points"),
    (np.linspace(0, 6, 360), np.zeros(360), np.zeros(360), "too_few_points"),
    (np.full(360, np.nan), np.full(360, np.nan), np.full(360, 15), "too_few_points"),
    (np.linspace(100, 200, 360), np.full(360, 2.0), np.full(360, 15), "too_few_points"),
    ([0.5], [2.0], [15], "too_few_points"),
    ([0.5, 1.0], [2.0], [15], "bad_scan"),
    (["a"], [2.0], [15], "bad_scan"),
])
def test_a_bad_scan_is_a_status_never_an_exception(angle, distance, quality, status):
    result = perceive(angle, distance, quality)
    assert result.status == status and result.heading is None
    assert result.reason == STATUSES[status]


def test_a_scan_of_noise_gives_no_heading():
    rng = np.random.default_rng(1)
    result = perceive(rng.uniform(-np.pi, np.pi, 360), rng.uniform(1, 5, 360), np.full(360, 15))
    assert result.status in ("no_walls", "no_column") and result.heading is None


def test_noise_samples_do_not_break_a_scan():
    angle, distance, quality = scan_of(near_the_column(load_scene("lab6x5")))
    distance = distance.copy()
    distance[::7] = np.nan
    distance[3::11] = -1.0
    assert perceive(angle, distance, quality).ok


LAB = near_the_column(load_scene("lab6x5"))
LAB_SCAN = scan_of(LAB)
LAB_RESULT = perceive(*LAB_SCAN)


@settings(max_examples=25, deadline=None)
@given(st.randoms(use_true_random=False))
def test_the_order_of_the_samples_does_not_matter(random):
    order = list(range(len(LAB_SCAN[0])))
    random.shuffle(order)
    result = perceive(*(np.asarray(a)[order] for a in LAB_SCAN))
    assert result == LAB_RESULT


@settings(max_examples=25, deadline=None)
@given(st.floats(-math.pi, math.pi))
def test_turning_the_car_turns_the_heading_and_nothing_else(turn):
    # The car turned by `turn` sees everything `turn` further clockwise.
    # With the heading tracked so far (turned too): whether one scan alone measures the column 1.3 m
    # away exactly enough depends on its noise draw against the bound, not on the turn's invariance.
    angle, distance, quality = LAB_SCAN
    result = perceive(angle - turn, distance, quality, heading_hint=LAB_RESULT.heading + turn)
    assert result.ok
    assert abs(wrap(result.heading - (LAB_RESULT.heading + turn))) < math.radians(0.05)
    np.testing.assert_allclose(result.column, LAB_RESULT.column, atol=0.01)
    assert len(result.neighbours) == len(LAB_RESULT.neighbours)
    for turned, still in zip(sorted((n.x, n.y) for n in result.neighbours),
                             sorted((n.x, n.y) for n in LAB_RESULT.neighbours)):
        np.testing.assert_allclose(turned, still, atol=0.05)  # the yaw grid is fixed in the body frame


def test_the_defaults_are_design_section_1():
    config = PerceptionConfig()
    assert (config.car_length, config.car_width, config.column_size) == (0.45, 0.30, 0.30)
    assert (config.column_from_north, config.column_from_east) == (0.50, 0.50)
    assert (config.sensor.range_min, config.sensor.range_max, config.sensor.mount_yaw) == (0.15, 12.0, 0.0)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.floats(allow_nan=True, allow_infinity=True, width=32),
                          st.floats(allow_nan=True, allow_infinity=True, width=32),
                          st.integers(0, 63)), max_size=400))
def test_no_scan_whatever_its_numbers_raises(samples):
    angle, distance, quality = (np.array(column, dtype=float) for column in zip(*samples)) if samples else ([], [], [])
    assert perceive(angle, distance, quality).status in STATUSES


@settings(max_examples=100, deadline=None)
@given(st.integers(0, 10_000), st.integers(20, 800))
def test_no_room_like_scan_raises(seed, samples):
    # Plausible but odd scans: few, clustered, repeated angles, a wall or two, a box.
    rng = np.random.default_rng(seed)
    angle = np.sort(rng.choice([rng.uniform(-np.pi, np.pi, samples), np.round(rng.uniform(-1, 1, samples), 1)]))
    walls = 1.0 / np.maximum(np.abs(np.cos(angle)), 0.1)
    distance = rng.choice([np.full(samples, 2.0), rng.uniform(0.1, 13, samples), walls])
    quality = rng.integers(0, 2, samples) * 15
    assert perceive(angle, distance, quality).status in STATUSES


@pytest.mark.parametrize("seed, car", [(15, "car0"), (204, "car0")])
def test_a_car_a_few_decimetres_before_a_far_wall_is_found(seed, car):
    # Random scenes whose car stands 0.3-0.5 m in front of a wall 4.8-5.6 m away: one segment with it.
    from carbot.sim.perception import MATCH_DISTANCE
    from carbot.world.generate import SENSING_CAR, random_scene

    scene = random_scene(seed)
    sensor = A1M8()
    scan = sensor.revolution(scene, SENSING_CAR, np.random.default_rng(seed))
    truth = ground_truth(scene, SENSING_CAR)
    result = perceive(*sensor.config.body_frame(scan.angle_deg, scan.distance_mm), scan.quality,
                      heading_hint=truth.heading)
    assert result.ok
    assert min(math.hypot(n.x - truth.neighbours[car][0], n.y - truth.neighbours[car][1])
               for n in result.neighbours) <= MATCH_DISTANCE


@pytest.mark.xfail(strict=True, reason="not met at the real A1's 1.15° (6.4 Hz; it was at the old fake's 0.99°): "
                                       "the face's ~9 returns pass for a car in 7 of 40 scans (docs/lidar.md)")
def test_a_straight_face_a_little_longer_than_a_car_seen_whole_is_no_car():
    # A box's 0.58 m face head-on at 3 m: its noisy returns fit a car's L (0.45 m side and a bit of the
    # 0.30 m one) as well as a line, and no car has a face that long.
    scene = Scene.from_dict({"room": {"size": [6.0, 5.0]}, "cars": [{"name": "a", "pose": [1.0, 2.0, 0.4]}],
                             "boxes": [{"centre": [4.5, 2.3], "size": [0.8, 0.58], "yaw": 0.0}]})
    results = [perceive(*scan_of(scene, seed=seed)) for seed in range(10)]
    assert sum(result.ok for result in results) >= 8  # the column seen
    assert all(result.neighbours == () for result in results)


@given(st.floats(min_value=0.0, max_value=20.0))
def test_the_noise_of_one_distance_is_the_noise_model_s(distance):
    config = PerceptionConfig()
    assert config.noise_at(distance) == float(config.noise(np.array([distance]))[0])


@pytest.mark.xfail(strict=True, reason="not met at the real A1's 1.15° (6.4 Hz): no misfit, but the half-hidden car "
                                       "is found in 44 of 200 scans, not 100 (docs/lidar.md)")
def test_a_mixed_pixel_at_the_edge_of_a_half_hidden_car_does_not_move_its_centre_by_a_width():
    # From a swarm run (wedge7): a car 3.4 m off, its near end hidden behind a car at 2.5 m. The beam
    # across that edge returned a distance between the two; kept at the end of the far car's returns,
    # it made the fit place the side it sees a car's width nearer, and the car 0.31 m off. Here the
    # same scene, shifted by a few cm each time (where the samples fall), every edge beam mixed.
    room = load_scene("room10x8").config
    sensor = A1M8(A1M8Config(mixed_return=1.0))
    misfits, found = [], 0
    for seed in range(200):
        rng = np.random.default_rng(seed)
        me, yaw = np.array([2.0, 5.0]) + rng.uniform(-0.05, 0.05, 2), -1.44 + rng.uniform(-0.05, 0.05)
        near, far = me + (2.45, -0.56), me + (3.17, -1.19)
        scene = Scene.from_dict({"room": {"size": list(room.room.size)}, "column": room.column.__dict__,
                                 "cars": [{"name": "a", "pose": [*me, yaw]}, {"name": "near", "pose": [*near, 1.19]},
                                          {"name": "far", "pose": [*far, 1.13]}]}, source="test")
        for n in perceive(*scan_of(scene, seed=seed, sensor=sensor)).neighbours:
            error = math.hypot(n.x - (far[0] - me[0]), n.y - (far[1] - me[1]))
            found += error < 0.12
            if 0.12 <= error < 0.45:
                misfits.append((seed, round(error, 3)))
    assert not misfits
    assert found >= 100  # half visible, it is found in most scans


def test_a_return_between_two_surfaces_at_an_edge_is_cut_off_from_both():
    # The far car's returns, with the beam across the edge of a nearer one in front of them: within what
    # a slanted surface may give, but off both surfaces more than one seen head-on does.
    near, mixed, far = [2.33, 2.30, 2.33], [2.93], [3.20, 3.27, 3.20, 3.24, 3.25, 3.24]
    distance = np.full(360, 6.5)
    distance[60:73] = near + mixed + far + [6.78, 6.64, 6.34]
    angle = np.radians(np.arange(360.0)) - math.pi
    config = PerceptionConfig()
    segs = segment(prepare(angle, distance, np.full(360, 40), config), config)
    label = dict(zip(np.round(np.degrees(segs.angle)).astype(int) % 360, segs.label))
    edge = 60 + len(near)  # the mixed return's sample (degrees from -180)
    assert label[(edge - 180) % 360] not in (label[(edge - 181) % 360], label[(edge - 179) % 360])
    assert len({label[(k - 180) % 360] for k in range(edge + 1, edge + 1 + len(far))}) == 1


@pytest.mark.parametrize("orientation", [0.0, 0.7, -2.0])
def test_a_car_fitted_into_the_column_is_none(orientation):
    # With the column hidden, perception places it by the walls (`column_from_heading`); its returns
    # that the square leaves out (noise at 5 m is 5 cm) were once fitted as a 3-return car 0.1 m
    # from its centre, which a car in a swarm then planned with.
    from carbot.perception.cars import CarFit
    from carbot.perception.column import Column
    from carbot.perception.perceive import _on_the_column
    from carbot.perception.walls import Room

    config = PerceptionConfig()
    room = Room(orientation, np.full(4, 5.0), np.empty(0, dtype=int), np.empty(0, dtype=int))
    column = Column(0, np.array([3.0, 2.0]), np.empty(0, dtype=int), seen=False)
    c, s = math.cos(orientation), math.sin(orientation)
    body = np.array([c * 3.0 - s * 2.0, s * 3.0 + c * 2.0])  # the column's centre in the body frame

    def car(offset, yaw):  # offset from the column's centre in the room frame, yaw in the body frame
        du, dv = offset
        return CarFit(body + (c * du - s * dv, s * du + c * dv), yaw + orientation, 3)

    assert _on_the_column(car((0.1, 0.0), 0.0), room, column, config)
    assert _on_the_column(car((0.0, 0.22), 0.0), room, column, config)  # its side 8 cm into it
    # Standing against a face, 2 cm off it, end-on or side-on: a car.
    assert not _on_the_column(car((0.15 + 0.02 + 0.225, 0.0), 0.0), room, column, config)
    assert not _on_the_column(car((0.0, 0.15 + 0.02 + 0.15), 0.0), room, column, config)
    assert not _on_the_column(car((0.0, 0.15 + 0.02 + 0.225), math.pi / 2), room, column, config)


@pytest.mark.parametrize("wall", ["east", "north"])
@pytest.mark.parametrize("pose", [(1.0, 2.5, 0.6), (4.7, 3.4, 0.1), (3.0, 2.0, 2.0), (4.5, 1.0, 2.5),
                                  (5.24, 2.6, 0.8), (2.3, 4.24, -0.8)])
def test_an_open_door_in_a_wall_that_places_the_column_is_a_gap_in_the_wall_not_a_wall_behind(wall, pose):
    # A corridor 2 m deep behind an open door: its end wall, seen through the door, is the outermost
    # line that way, and the column stands 0.5 m from the wall, not from it. Before, no scan of such a
    # room told north, from anywhere (0 of 120 here): every furnished trial with such a door failed.
    # The poses: far off, looking through at a slant; beside the door; across the room; 0.76 m in front
    # of the east door, of the north door (a car of the furnished square's seed 18 never told north there).
    at = 2.8 if wall == "east" else 2.5
    scene = Scene.from_dict({"room": {"size": [6.0, 5.0]}, "cars": [{"name": "a", "pose": list(pose)}],
                             "doors": [{"wall": wall, "at": at, "width": 0.9, "depth": 2.0}]})
    ok = [result for result in (perceive(*scan_of(scene, seed=seed)) for seed in range(10)) if result.ok]
    assert len(ok) >= 7
    for result in ok:
        assert abs(math.degrees(wrap(result.heading - pose[2]))) < 1.0
        distance = {w.side: w.distance for w in result.walls}[wall]
        assert abs(distance - (6.0 - pose[0] if wall == "east" else 5.0 - pose[1])) < 0.03


@pytest.mark.parametrize("seed", [102, 253, 580, 1280, 1282, 1321])
def test_a_line_of_clutter_with_the_room_seen_through_a_gap_in_it_never_gives_a_wrong_heading(seed):
    # The random scenes (tools/eval_perception.py --corners, no doors) where a line in front of a wall
    # has the room behind seen only through a gap in it, as a wall with a door would: returns off
    # different things that line up, 0.2-3.7 m off. Seed 1321's, 0.2 m off, gave a heading 180 degrees
    # off before lines that near were left out.
    scene, scan = seen_scene(seed, A1M8(), corners=True)
    result = perceive(*A1M8().config.body_frame(scan.angle_deg, scan.distance_mm), scan.quality)
    assert not result.ok or abs(math.degrees(wrap(result.heading - scene.pose(SENSING_CAR).yaw))) < 1.0


def test_a_line_of_clutter_taken_for_a_wall_with_a_door_does_not_turn_the_room():
    # The furnished square's seed 23 (a door in the north wall; the bin in the south-east corner where
    # the column would be if south were north): one scan of car c2 had a line of clutter 2.2 m off pass
    # for a wall with a door, its returns turned the room's orientation 7.6 degrees, and the column
    # fitted in the turned frame: a heading 7.8 degrees off. A door changes which line is a wall, not
    # the orientation (the true doors' walls turn it by 0.2 degrees at most).
    scene = Scene.from_dict({
        "room": {"size": [6.0, 5.0]},
        "cars": [{"name": "c0", "pose": [0.682, 3.267, 2.221]}, {"name": "c1", "pose": [3.749, 3.714, -3.027]},
                 {"name": "c2", "pose": [3.926, 2.71, 2.208]}, {"name": "c3", "pose": [2.696, 3.406, -2.354]}],
        "boxes": [{"centre": [3.334, 0.202], "size": [1.661, 0.353]}, {"centre": [1.508, 4.749], "size": [1.483, 0.39]},
                  {"centre": [0.182, 1.485], "size": [1.113, 0.282], "yaw": 1.571},
                  {"centre": [0.502, 0.635], "size": [0.318, 0.294]}],
        "posts": [{"centre": [5.527, 0.422], "radius": 0.139}],
        "chairs": [{"centre": [1.081, 0.866], "yaw": -2.067, "leg": "round"},
                   {"centre": [2.603, 2.509], "yaw": -2.688, "leg": "square"}],
        "people": [{"path": [[4.854, 3.129], [1.58, 2.097]], "speed": 0.383}],
        "doors": [{"wall": "north", "at": 3.89, "width": 0.914, "depth": 1.233}]})
    for seed in range(20):
        result = perceive(*scan_of(scene, "c2", seed=seed))
        assert not result.ok or abs(math.degrees(wrap(result.heading - 2.208))) < 1.0


@pytest.mark.parametrize("pose", [(1.0, 2.5, 0.6), (3.0, 2.0, 2.0), (4.5, 1.0, 2.5)])
def test_a_shelf_along_a_wall_seen_past_its_end_is_not_the_wall(pose):
    # A shelf 0.5 m deep along the east wall, the wall seen past its north end: not a wall with a door.
    scene = Scene.from_dict({"room": {"size": [6.0, 5.0]}, "cars": [{"name": "a", "pose": list(pose)}],
                             "boxes": [{"centre": [5.72, 1.2], "size": [1.6, 0.5], "yaw": math.pi / 2}]})
    ok = [result for result in (perceive(*scan_of(scene, seed=seed)) for seed in range(10)) if result.ok]
    assert len(ok) >= 5
    for result in ok:
        assert abs({w.side: w.distance for w in result.walls}["east"] - (6.0 - pose[0])) < 0.03


def test_a_bin_where_the_column_would_be_in_another_corner_never_gives_a_wrong_heading():
    # The column hidden behind a crate; a round bin 0.30 m across 0.5 m from the south and west walls,
    # where the column would stand if south were north. One scan cannot tell them apart at 3 m: it
    # must not claim the bin's heading (it did, before issue 25: the bin alone in view passed).
    scene = Scene.from_dict({"room": {"size": [6.0, 5.0]}, "cars": [{"name": "a", "pose": [2.6, 2.2, 0.3]}],
                             "boxes": [{"centre": [4.6, 3.8], "size": [0.8, 0.2], "yaw": -0.8}],
                             "posts": [{"centre": [0.5, 0.5], "radius": 0.15}]})
    assert ground_truth(scene, "a").column_visible == 0.0
    for seed in range(10):
        result = perceive(*scan_of(scene, seed=seed))
        assert not result.ok or abs(math.degrees(wrap(result.heading - 0.3))) < 1.0
        result = perceive(*scan_of(scene, seed=seed), by_corners=True)  # the daemon's fallback, no heading yet
        assert not result.ok or abs(math.degrees(wrap(result.heading - 0.3))) < 1.0


def test_a_box_of_the_column_s_size_a_little_off_its_place_is_told_apart_near_by():
    # A 0.30 m box 0.58 m from the south and 0.5 m from the west wall; the car 1 m from it, the column
    # 5 m away and seen. Near by, one scan measures the box 8 cm off the column's place.
    scene = Scene.from_dict({"room": {"size": [6.0, 5.0]}, "cars": [{"name": "a", "pose": [1.4, 1.5, 0.0]}],
                             "boxes": [{"centre": [0.5, 0.58], "size": [0.3, 0.3]}]})
    for seed in range(5):
        result = perceive(*scan_of(scene, seed=seed))
        assert not result.ok or abs(math.degrees(wrap(result.heading))) < 1.0


def test_the_column_just_beyond_1_5_m_with_its_faces_nearer_tells_north_alone():
    # Car a after its first step in the e-stop tests' scene (tests/test_daemon_estop.py): the column's
    # centre 1.55 m away, its faces within 1.5 m, where the A1's noise is 0.5 mm, not 1 %; car b hides
    # the south-west corner. An e-stop in the next step leaves the car here with no heading to go on;
    # the faces' own noise tells the column exactly (the noise at its centre never did: 0 of 20).
    scene = load_scene("lab6x5_square")
    scene.set_pose("a", (4.18, 3.68, 0.69))
    results = [perceive(*scan_of(scene, seed=seed)) for seed in range(20)]
    assert all(abs(math.degrees(wrap(result.heading - 0.69))) < 1.0 for result in results if result.ok)
    assert sum(result.ok for result in results) >= 10


@pytest.mark.parametrize("distance", [1.2, 1.55])
@pytest.mark.parametrize("radius", [0.15, 0.17])
def test_a_bin_near_by_where_the_column_would_be_is_never_exact(distance, radius):
    # The column hidden behind a crate; a round bin 0.5 m from the south and east walls, where the
    # column would stand if east were north, seen from near by: its returns' medians can lie where
    # the column's faces would, but they spread about them by centimetres (a round side), and one
    # scan must not claim its heading (within 1.5 m it did, before the faces' spread was asked).
    pose = [5.5 + distance * math.cos(2.3), 0.5 + distance * math.sin(2.3), -0.69]
    scene = Scene.from_dict({"room": {"size": [6.0, 5.0]}, "cars": [{"name": "a", "pose": pose}],
                             "boxes": [{"centre": [4.9, 3.0], "size": [0.9, 0.2], "yaw": -0.9}],
                             "posts": [{"centre": [5.5, 0.5], "radius": radius}]})
    assert ground_truth(scene, "a").column_visible == 0.0
    for seed in range(10):
        assert not perceive(*scan_of(scene, seed=seed)).ok
