"""Draw a `carbot record` file's Foxglove channels top-down, as a 3D panel in the room frame would show them.

    PYTHONPATH=. .venv/bin/python tools/render_recording.py RUN.mcap OUT.png [--at S]

Reads only what Foxglove reads: /room and /swarm (SceneUpdate), /tf
(FrameTransform) and /lidar (PointCloud), with the plain `mcap` reader and
its protobuf decoder, at --at seconds into the recording (default: its end).
Each car's last revolution is placed by its last transform room → car, so
the points land on the walls only if the transforms and the scans agree.
For docs/telemetry.md, where the Foxglove app itself cannot be run.
"""

from __future__ import annotations

import argparse
import math

import numpy as np
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory


def _yaw(q) -> float:
    return 2 * math.atan2(q.z, q.w)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("recording")
    parser.add_argument("out")
    parser.add_argument("--at", type=float, help="seconds into the recording (default: its end)")
    args = parser.parse_args()
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    decode = DecoderFactory()
    entities, transforms, clouds = {}, {}, {}
    first = None
    with open(args.recording, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages(
                topics=["/room", "/swarm", "/tf", "/lidar"], log_time_order=True):
            first = message.log_time if first is None else first
            if args.at is not None and message.log_time - first > args.at * 1e9:
                break
            data = decode.decoder_for(channel.message_encoding, schema)(message.data)
            if channel.topic in ("/room", "/swarm"):
                entities.update({e.id: e for e in data.entities})
            elif channel.topic == "/tf":
                transforms[data.child_frame_id] = data
            else:
                clouds[data.frame_id] = data
    fig, ax = plt.subplots(figsize=(8, 6.8))
    for entity in entities.values():
        for line in entity.lines:
            xy = np.array([(p.x, p.y) for p in line.points])
            if line.type == 2:  # LINE_LIST: pairs
                for a, b in zip(xy[::2], xy[1::2]):
                    ax.plot(*np.array([a, b]).T, color=(line.color.r, line.color.g, line.color.b), lw=2)
            else:
                ax.plot(*xy.T, color=(line.color.r, line.color.g, line.color.b), lw=1, ls="--")
        for cube in entity.cubes:
            c = cube.color
            yaw, (x, y) = _yaw(cube.pose.orientation), (cube.pose.position.x, cube.pose.position.y)
            u = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1], [1, 1]]) * (cube.size.x / 2, cube.size.y / 2)
            r = np.array([[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]])
            ax.fill(*(u @ r.T + (x, y)).T, color=(c.r, c.g, c.b), alpha=c.a)
        for cylinder in entity.cylinders:
            c = cylinder.color
            ax.add_patch(plt.Circle((cylinder.pose.position.x, cylinder.pose.position.y), cylinder.size.x / 2,
                                    fill=False, color=(c.r, c.g, c.b), lw=2))
        for sphere in entity.spheres:
            c = sphere.color
            ax.plot(sphere.pose.position.x, sphere.pose.position.y, "+", color=(c.r, c.g, c.b), ms=10, mew=2)
        for text in entity.texts:
            ax.annotate(text.text, (text.pose.position.x, text.pose.position.y), fontsize=8,
                        xytext=(6, 6), textcoords="offset points")
    for frame, cloud in clouds.items():
        car = frame.removesuffix("/lidar")
        if car not in transforms:
            continue
        t = transforms[car]
        points = np.frombuffer(cloud.data, dtype="<f4").reshape(-1, cloud.point_stride // 4)[:, :2].astype(float)
        yaw = _yaw(t.rotation)
        r = np.array([[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]])
        ax.scatter(*(points @ r.T + (t.translation.x, t.translation.y)).T, s=2, color="k")
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.set_xlabel("x, east (m) — room frame, origin the column's centre")
    ax.set_ylabel("y, north (m)")
    ax.set_title(f"{args.recording.rsplit('/', 1)[-1]}: /room, /swarm, /tf and /lidar, top-down")
    fig.tight_layout()
    fig.savefig(args.out, dpi=100)


if __name__ == "__main__":
    main()
