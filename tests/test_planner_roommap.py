"""RoomMap: what a car believes across scans, furniture (never seen through) or a car (moved in)."""

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from carbot.perception import Neighbour, perceive
from carbot.planner.roommap import FITTED_SPREAD, WALL_SCANS, RoomMap
from carbot.world import A1M8, Scene, ground_truth

SENSOR = A1M8()
# The lab with a round bin 0.30 m across and a box the column's size near the south-west corner: car
# fits in one scan, and no car.
ROOM = {"room": {"size": [6.0, 5.0]},
        "posts": [{"centre": [0.5, 4.5], "radius": 0.15}],
        "boxes": [{"centre": [0.55, 0.6], "size": [0.26, 0.26]}]}


def look(scene, seed, car="a"):
    """One scan of `car`, perceived with its true heading as the tracked one (the map needs ok scans)."""
    raw = SENSOR.revolution(scene, car, np.random.default_rng(seed))
    angle, distance = SENSOR.config.body_frame(raw.angle_deg, raw.distance_mm)
    return perceive(angle, distance, raw.quality, heading_hint=ground_truth(scene, car).heading), angle, distance


def kind_near(room_map, scene, car, where, within=0.3):
    """What the map believes the thing fitted near `where` (room, m) is, or None if nothing was fitted there."""
    me = ground_truth(scene, car).position
    for n, kind in room_map.kinds:
        if np.hypot(me[0] + n.x - where[0], me[1] + n.y - where[1]) < within:
            return kind
    return None


def test_furniture_is_never_a_car_and_a_car_that_moves_in_is():
    scene = Scene.from_dict({**ROOM, "cars": [{"name": "a", "pose": [3.0, 2.5, 0.3]},
                                              {"name": "b", "pose": [1.5, 3.0, 1.0]}]})
    room_map = RoomMap(others=1)
    kinds = {"bin": set(), "box": set(), "b": set()}
    t = 0.0
    for step, (dx, dy) in enumerate([(0, 0), (0.4, 0), (0.4, 0.4), (0, 0.4), (-0.3, 0.2)] * 2):
        scene.set_pose("a", (3.0 + dx, 2.5 + dy, 0.3))
        for seed in range(2):
            seen, angle, distance = look(scene, 10 * step + seed)
            assert seen.ok
            room_map.update(seen, angle, distance, t)
            t += 0.2
            kinds["bin"].add(kind_near(room_map, scene, "a", (0.5, 4.5)))
            kinds["box"].add(kind_near(room_map, scene, "a", (0.55, 0.6)))
            kinds["b"].add(kind_near(room_map, scene, "a", scene.pose("b")[:2]))
    assert "car" not in kinds["bin"] | kinds["box"]
    assert "car" not in kinds["b"]  # it has not moved: unconfirmed, as furniture is
    # b drives to a place a has seen empty: from its second scan there, a car; then the one other car
    # is confirmed, and whatever else was fitted is furniture, left out.
    scene.set_pose("b", (4.5, 1.2, 0.0))
    after = []
    for seed in range(3):
        seen, angle, distance = look(scene, 100 + seed)
        planned = room_map.update(seen, angle, distance, t)
        t += 0.2
        after.append(kind_near(room_map, scene, "a", (4.5, 1.2)))
    assert after[1:] == ["car", "car"]
    me = ground_truth(scene, "a").position
    assert [(round(me[0] + n.x, 1), round(me[1] + n.y, 1)) for n in planned.neighbours] == [(4.5, 1.2)]
    assert room_map.belief.cars == 1 and room_map.belief.unconfirmed == 0


# Walk 1 met a face grazed by rays, then seen from the front (scan 111); walk 2 a scan laid down 25 cm
# off, its far column's fit resting on two or three returns (scan 4).
@pytest.mark.parametrize("walk, scans", [(1, 120), (2, 40)])
def test_a_corner_box_seen_from_a_car_wandering_about_is_never_a_car(walk, scans):
    # The furnished T's seed 2: a box 0.335 m square in the north-west corner, and a smaller one in
    # the south-west corner, 2-8 m from a car that wanders 0.2 m a scan: neither ever moved in.
    boxes = [((0.34, 7.30), 0.335), ((0.5, 0.6), 0.26)]
    scene = Scene.from_dict({"room": {"size": [10.0, 8.0]},
                             "boxes": [{"centre": list(c), "size": [side, side]} for c, side in boxes],
                             "cars": [{"name": "a", "pose": [2.5, 5.0, 0.3]}]})
    rng = np.random.default_rng(walk)
    room_map = RoomMap(others=4)
    x, y = 2.5, 5.0
    for step in range(scans):
        x, y = float(np.clip(x + rng.normal(0, 0.2), 1, 4)), float(np.clip(y + rng.normal(0, 0.2), 3.5, 6.5))
        scene.set_pose("a", (x, y, float(rng.uniform(-3, 3))))
        seen, angle, distance = look(scene, 1000 * walk + step)
        if seen.ok:
            room_map.update(seen, angle, distance, 0.2 * step)
            assert "car" not in [kind_near(room_map, scene, "a", c) for c, _ in boxes], f"scan {step}"


def test_the_walls_place_the_car_and_a_scan_they_and_the_column_disagree_on_is_not_laid_down():
    scene = Scene.from_dict({"room": {"size": [6.0, 5.0]}, "cars": [{"name": "a", "pose": [3.0, 2.5, 0.0]}]})
    seen, angle, distance = look(scene, 0)
    truth = np.asarray(ground_truth(scene, "a").position) - scene.column_centre

    def column_off(error: float):  # the column's fit `error` m off to the east
        return replace(seen, column=(seen.column[0] + error, seen.column[1]))

    room_map = RoomMap(others=1)
    assert np.allclose(room_map._position(column_off(0.25)), truth, atol=0.03)
    far_off = column_off(0.5)
    assert room_map.update(far_off, angle, distance, 0.0) is far_off and room_map.belief is None
    room_map.update(column_off(0.0), angle, distance, 0.2)
    assert room_map.belief is not None


def test_a_ray_through_a_fitted_centre_is_no_car():
    # Nothing stands 1 m east of car a: a car "fitted" there (a chair's legs, two legs) is seen through.
    scene = Scene.from_dict({"room": {"size": [6.0, 5.0]}, "cars": [{"name": "a", "pose": [3.0, 2.5, 0.0]}]})
    seen, angle, distance = look(scene, 0)
    ghost = Neighbour(1.0, 0.0, 1.0, 0.0, 0.0, 5)
    room_map = RoomMap(others=1)
    planned = room_map.update(replace(seen, neighbours=(ghost,)), angle, distance, 0.0)
    assert planned.neighbours == () and room_map.belief.see_through == 1


def test_a_person_walking_through_is_never_a_car():
    # A person walks to and fro between two cars that stand still; car a looks on.
    scene = Scene.from_dict({"room": {"size": [6.0, 5.0]},
                             "cars": [{"name": "a", "pose": [1.5, 2.5, 0.0]}, {"name": "b", "pose": [4.5, 3.8, 0.0]},
                                      {"name": "c", "pose": [4.5, 1.2, 0.0]}],
                             "people": [{"path": [[3.6, 0.6], [3.6, 4.4]], "speed": 0.6}]})
    room_map = RoomMap(others=2)
    t = 0.0
    for seed in range(40):
        seen, angle, distance = look(scene, seed)
        if seen.ok:
            room_map.update(seen, angle, distance, t)
            legs = np.mean([c for _, c, _ in scene.legs()], axis=0)
            assert kind_near(room_map, scene, "a", legs, within=0.35) != "car"
        scene.walk(0.18)
        t += 0.18


SCENE = Scene.from_dict({**ROOM, "cars": [{"name": "a", "pose": [3.0, 2.5, 0.3]},
                                          {"name": "b", "pose": [1.5, 3.0, 1.0]},
                                          {"name": "c", "pose": [4.6, 1.3, 2.0]}]})
SCANS = [look(SCENE, seed) for seed in range(3)]


@settings(max_examples=15, deadline=None)
@given(st.randoms(use_true_random=False))
def test_the_order_of_the_returns_and_of_the_neighbours_does_not_matter(random):
    def believe(shuffle):
        room_map = RoomMap(others=2)
        for t, (seen, angle, distance) in enumerate(SCANS):
            order = list(range(len(angle)))
            neighbours = list(seen.neighbours)
            if shuffle:
                random.shuffle(order)
                random.shuffle(neighbours)
            planned = room_map.update(replace(seen, neighbours=tuple(neighbours)), np.asarray(angle)[order],
                                      np.asarray(distance)[order], float(t))
        return planned.neighbours, room_map.belief

    assert believe(True) == believe(False)


def nearest(points, to):
    """The distance from each of `to` to the nearest of `points` (inf if there are none)."""
    if not len(points):
        return np.full(len(to), np.inf)
    return np.hypot(points[:, None, 0] - to[:, 0], points[:, None, 1] - to[:, 1]).min(axis=0)


def test_a_chair_leg_the_lidar_misses_in_some_scans_stays_solid():
    # A chair's 3 cm legs 0.3-0.8 m from car a: the A1M8 gets a return off such a leg in some scans
    # only, and the rays beside it cross its cell in the others. Once a leg within a step's reach
    # (0.6 m) has been seen twice, the planner gets a point within a cell of it in every scan (seen
    # once, it is noise as far as the map goes).
    scene = Scene.from_dict({"room": {"size": [6.0, 5.0]}, "cars": [{"name": "a", "pose": [3.0, 2.5, 0.0]}],
                             "chairs": [{"centre": [3.55, 2.65], "yaw": 0.3, "leg": "round"}]})
    legs = np.array([c for key, c, _ in scene.circles if key.startswith("chairs")]) - [3.0, 2.5]
    reach = np.hypot(legs[:, 0], legs[:, 1]) < 0.6
    room_map = RoomMap(others=1)
    hits = np.zeros(len(legs), dtype=int)
    for seed in range(30):
        seen, angle, distance = look(scene, seed)
        assert seen.ok
        room_map.update(seen, angle, distance, 0.18 * seed)
        hits += nearest(np.column_stack([distance * np.cos(angle), distance * np.sin(angle)]), legs) < 0.03
        kept = nearest(room_map.solid(), legs) < 0.04
        assert kept[reach & (hits >= 2)].all(), f"scan {seed}: legs seen {hits}, kept {kept}"
    assert (hits[reach] < 30).any()  # the case: some scans miss a leg within reach


def test_a_leg_the_scan_before_saw_is_kept_where_the_map_is_too_young_to_hold_it():
    # A closer look's map starts afresh: a 3 cm leg seen by one scan and missed by the next has not
    # the evidence to be solid yet, and a car looking closer drove into one 0.67 m off (furnished T,
    # seed 22). What the scan before saw is kept: with this scan's returns and the solid cells, the
    # planner has every leg within reach that either of the two scans saw.
    scene = Scene.from_dict({"room": {"size": [6.0, 5.0]}, "cars": [{"name": "a", "pose": [3.0, 2.5, 0.0]}],
                             "chairs": [{"centre": [3.55, 2.65], "yaw": 0.3, "leg": "round"}]})
    legs = np.array([c for key, c, _ in scene.circles if key.startswith("chairs")]) - [3.0, 2.5]
    reach = np.hypot(legs[:, 0], legs[:, 1]) < 0.6
    room_map, seen_before, only_before = RoomMap(others=1), None, 0
    for seed in range(30):
        seen, angle, distance = look(scene, seed)
        room_map.update(seen, angle, distance, 0.18 * seed)
        returns = np.column_stack([distance * np.cos(angle), distance * np.sin(angle)])  # heading 0
        seen_now, solid = nearest(returns, legs) < 0.03, nearest(room_map.solid(), legs) < 0.04
        if seen_before is not None:
            kept = nearest(np.vstack([returns, room_map.solid(), room_map.hit_before()]), legs) < 0.04
            assert kept[reach & seen_before].all(), f"scan {seed}: seen before {seen_before}, kept {kept}"
            only_before += int((reach & seen_before & ~seen_now & ~solid).any())
        seen_before = seen_now
    assert only_before  # the case: a leg within reach the scan before saw, this one missed, not solid


def test_furniture_once_known_does_not_take_a_hidden_cars_slot():
    # a looks round; b moves in and is confirmed: the one other car. Then b is out of sight (behind
    # something, gone): the bin and the box that passed for cars are still furniture, never planned with.
    scene = Scene.from_dict({**ROOM, "cars": [{"name": "a", "pose": [3.0, 2.5, 0.3]},
                                              {"name": "b", "pose": [1.5, 3.0, 1.0]}]})
    room_map = RoomMap(others=1)
    t = 0.0
    for step, (dx, dy) in enumerate([(0, 0), (0.4, 0), (0.4, 0.4), (0, 0.4)]):
        scene.set_pose("a", (3.0 + dx, 2.5 + dy, 0.3))
        seen, angle, distance = look(scene, step)
        room_map.update(seen, angle, distance, t)
        t += 0.2
    scene.set_pose("b", (4.5, 1.2, 0.0))
    for seed in range(3):
        seen, angle, distance = look(scene, 100 + seed)
        room_map.update(seen, angle, distance, t)
        t += 0.2
    assert room_map.belief.cars == 1
    alone = Scene.from_dict({**ROOM, "cars": [{"name": "a", "pose": scene.pose("a")}]})
    for seed in range(3):
        seen, angle, distance = look(alone, 200 + seed)
        planned = room_map.update(seen, angle, distance, t)
        t += 0.2
        assert planned.neighbours == () and room_map.belief.unconfirmed == 0
        assert kind_near(room_map, alone, "a", (0.5, 4.5)) in ("static", None)


def test_furniture_stays_furniture_from_every_side_it_is_seen():
    # The furnished T's seed 3: a bin near the south-west corner and a box in the north-west one of the
    # 10 x 8 m room, seen by car a from 4-7 m about the middle. Then both other cars move in (one scan
    # confirms them both): the rest is furniture. Then c stands hidden (out of the room here) and a
    # wanders on: from another side, the bin's and the box's outlines are fitted up to 0.2 m off where
    # they were, and must not take c's slot.
    things = [(0.56, 0.67), (0.65, 7.29)]
    scene = Scene.from_dict({"room": {"size": [10.0, 8.0]}, "posts": [{"centre": list(things[0]), "radius": 0.14}],
                             "boxes": [{"centre": list(things[1]), "size": [0.25, 0.38]}],
                             "cars": [{"name": "a", "pose": [5.0, 4.0, 0.3]}, {"name": "b", "pose": [8.5, 1.5, 2.0]},
                                      {"name": "c", "pose": [8.5, 6.0, 2.0]}]})
    rng = np.random.default_rng(4)
    room_map = RoomMap(others=2)
    t, kinds = 0.0, []

    def wander(scans: int, seed: int) -> None:
        nonlocal t
        for step in range(scans):
            scene.set_pose("a", (float(rng.uniform(4, 7)), float(rng.uniform(3, 6)), float(rng.uniform(-3, 3))))
            seen, angle, distance = look(scene, seed + step)
            if seen.ok:
                room_map.update(seen, angle, distance, t)
                kinds.extend(kind_near(room_map, scene, "a", c) for c in things)
            t += 0.2

    wander(40, 0)
    scene.set_pose("b", (7.5, 2.0, 0.0))
    scene.set_pose("c", (3.0, 5.5, 0.0))
    kinds.clear()
    wander(5, 100)
    assert room_map.belief.cars == 2 and "static" in kinds
    scene.set_pose("c", (20.0, 20.0, 0.0))
    kinds.clear()
    wander(100, 200)
    assert "unconfirmed" not in kinds and "car" not in kinds


def test_a_car_that_moves_in_beside_furniture_is_a_car():
    # Where furniture's fits spread (up to FITTED_SPREAD about its place), a car that moved in is
    # still a car: a car back beside where it had stood at the start (a place made furniture once
    # every other car was confirmed) was left out of the plan.
    scene = Scene.from_dict({"room": {"size": [6.0, 5.0]}, "cars": [{"name": "a", "pose": [1.5, 2.5, 0.0]},
                                                                    {"name": "b", "pose": [4.5, 4.0, 0.0]}]})
    room_map = RoomMap(others=1)
    for seed in range(3):
        seen, angle, distance = look(scene, seed)
        room_map.update(seen, angle, distance, 0.2 * seed)
    scene.set_pose("b", (4.0, 1.5, 0.0))  # where a has seen the floor empty
    room_map._static.append(np.array([4.0 + FITTED_SPREAD - 0.05, 1.5]) - scene.column_centre)
    kinds = []
    for seed in range(3, 6):
        seen, angle, distance = look(scene, seed)
        room_map.update(seen, angle, distance, 0.2 * seed)
        kinds.append(kind_near(room_map, scene, "a", (4.0, 1.5)))
    assert kinds[1:] == ["car", "car"]


def test_a_box_in_a_corner_is_never_planned_with_while_the_cars_confirmed_are_fewer_than_the_others():
    # The furnished wedge's seed 1: a box of 0.43 x 0.36 m in the north-west corner of the 10 x 8 m room,
    # fitted as a car from 3-6 m. Of six other cars, a car seldom confirms all six in one scan; the box
    # had held a car's place in the plans of every car, for the whole run. Car b has not moved either:
    # it is kept, unconfirmed. (The west wall is known from the WALL_SCANS-th scan.)
    box = (0.5, 7.38)
    scene = Scene.from_dict({"room": {"size": [10.0, 8.0]}, "boxes": [{"centre": list(box), "size": [0.43, 0.36]}],
                             "cars": [{"name": "a", "pose": [3.0, 5.0, 0.3]}, {"name": "b", "pose": [5.5, 6.0, 1.0]}]})
    rng = np.random.default_rng(7)
    room_map = RoomMap(others=6)
    kinds: dict[str, list] = {"box": [], "b": []}
    laid = 0
    for step in range(40):
        scene.set_pose("a", (float(rng.uniform(2.5, 4)), float(rng.uniform(4, 6)), float(rng.uniform(-3, 3))))
        seen, angle, distance = look(scene, 300 + step)
        if not seen.ok:
            continue
        planned = room_map.update(seen, angle, distance, 0.2 * step)
        laid += 1
        if laid < WALL_SCANS:
            continue
        me = ground_truth(scene, "a").position
        assert all(np.hypot(me[0] + n.x - box[0], me[1] + n.y - box[1]) > 0.5 for n in planned.neighbours)
        kinds["box"].append(kind_near(room_map, scene, "a", box))
        kinds["b"].append(kind_near(room_map, scene, "a", scene.pose("b")[:2]))
    assert kinds["box"].count("static") >= 10  # fitted as a car, and left out
    assert "unconfirmed" in kinds["b"] and "static" not in kinds["b"]


def test_a_car_that_starts_in_a_corner_is_a_car_once_it_drives_out():
    scene = Scene.from_dict({"room": {"size": [6.0, 5.0]}, "cars": [{"name": "a", "pose": [3.0, 2.5, 0.3]},
                                                                    {"name": "b", "pose": [0.6, 0.55, 0.2]}]})
    room_map = RoomMap(others=1)
    before = []
    for seed in range(5):
        seen, angle, distance = look(scene, seed)
        room_map.update(seen, angle, distance, 0.2 * seed)
        before.append(kind_near(room_map, scene, "a", (0.6, 0.55)))
    assert before[WALL_SCANS - 1:] == ["static"] * (6 - WALL_SCANS)  # once the south and west walls are known
    scene.set_pose("b", (1.8, 1.3, 0.2))  # where a has seen the floor empty
    after = []
    for seed in range(5, 8):
        seen, angle, distance = look(scene, seed)
        planned = room_map.update(seen, angle, distance, 0.2 * seed)
        after.append(kind_near(room_map, scene, "a", (1.8, 1.3)))
    assert after[1:] == ["car", "car"] and len(planned.neighbours) == 1
