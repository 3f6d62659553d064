"""bag_render: a trial's bag as an animation (GIF, or MP4 where ffmpeg exists) of the robot, the
box and the palms, from the bag alone.

The robot is drawn from the recorded /robot_description and /joint_states placed at the base's
ground truth (sim_bridge.transforms.LinkTree, robot_state_publisher's math), so bags without /tf
render too; every link with a box collision shape is drawn as its box's edges (the chassis, the
torso, each palm's heel and tips halves), every joint as a stick from its parent link's origin
to its child's (the arms), the box from its ground truth and the scenario's box size. Two views,
top (x-y) and side (x-z) in the world frame, captioned with the sim time and the policy's state.
matplotlib only (Pillow writes the GIF).

    bag_render BAG [-o trial.gif] [--scenario platform] [--period 0.5] [--fps 10]
"""

from __future__ import annotations

import argparse
import bisect
import json
import sys
import xml.etree.ElementTree as ET
from itertools import product
from pathlib import Path

import numpy as np

# the 12 edges of a box, as pairs of corner indices (corner bits: x, y, z)
EDGES = [(a, b) for a in range(8) for b in range(a + 1, 8) if bin(a ^ b).count("1") == 1]
CORNERS = np.array(list(product((-0.5, 0.5), repeat=3)))[:, ::-1]  # index bits: x (1), y (2), z (4)


def rotation(q) -> np.ndarray:
    """3x3 rotation matrix of a unit quaternion (x, y, z, w)."""
    x, y, z, w = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def box_corners(position, quaternion, size) -> np.ndarray:
    """The 8 world corners of a box of `size` at a pose (CORNERS' order)."""
    return np.asarray(position) + (CORNERS * np.asarray(size)) @ rotation(quaternion).T


def collision_boxes(urdf_xml: str) -> dict[str, list[tuple[np.ndarray, np.ndarray, np.ndarray]]]:
    """Per link: (origin xyz, origin quaternion, size) of each box collision shape."""
    out: dict[str, list] = {}
    for link in ET.fromstring(urdf_xml).iter("link"):
        for collision in link.iter("collision"):
            box = collision.find("geometry/box")
            if box is None:
                continue
            origin = collision.find("origin")
            xyz = np.array(
                [
                    float(v)
                    for v in (origin.get("xyz", "0 0 0") if origin is not None else "0 0 0").split()
                ]
            )
            roll, pitch, yaw = (
                float(v)
                for v in (origin.get("rpy", "0 0 0") if origin is not None else "0 0 0").split()
            )
            cr, sr, cp, sp, cy, sy = (
                np.cos(roll / 2),
                np.sin(roll / 2),
                np.cos(pitch / 2),
                np.sin(pitch / 2),
                np.cos(yaw / 2),
                np.sin(yaw / 2),
            )
            quat = np.array(
                [
                    sr * cp * cy - cr * sp * sy,
                    cr * sp * cy + sr * cp * sy,
                    cr * cp * sy - sr * sp * cy,
                    cr * cp * cy + sr * sp * sy,
                ]
            )
            out.setdefault(link.get("name"), []).append(
                (xyz, quat, np.array([float(v) for v in box.get("size").split()]))
            )
    return out


class Series:
    """Time-ordered (stamp, value) samples with the latest value at or before a time."""

    def __init__(self) -> None:
        self.times: list[float] = []
        self.values: list = []

    def add(self, t: float, value) -> None:
        self.times.append(t)
        self.values.append(value)

    def at(self, t: float):
        i = bisect.bisect_right(self.times, t) - 1
        return self.values[max(i, 0)] if self.values else None


def read_bag(bag: Path) -> dict:
    """What the drawing needs from the bag: URDF, joint states, base and box truth, states."""
    from geometry_msgs.msg import PoseStamped
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String

    from palm_bags.bag_reader import BagReader

    topics = {
        "/robot_description",
        "/joint_states",
        "/sim/ground_truth/base",
        "/sim/ground_truth/box",
        "/refining_policy/state",
    }
    data = {"urdf": None, "joints": Series(), "base": Series(), "box": Series(), "state": Series()}
    for message in BagReader(bag).messages(topics):
        if message.topic == "/robot_description":
            data["urdf"] = deserialize_message(message.data, String).data
        elif message.topic == "/joint_states":
            msg = deserialize_message(message.data, JointState)
            data["joints"].add(_seconds(msg.header.stamp), (list(msg.name), list(msg.position)))
        elif message.topic == "/refining_policy/state":
            data["state"].add(
                message.log_time * 1e-9, deserialize_message(message.data, String).data
            )
        else:
            msg = deserialize_message(message.data, PoseStamped)
            p, o = msg.pose.position, msg.pose.orientation
            data[message.topic.rsplit("/", 1)[1]].add(
                _seconds(msg.header.stamp), ((p.x, p.y, p.z), (o.x, o.y, o.z, o.w))
            )
    if data["urdf"] is None or not data["base"].times or not data["joints"].times:
        raise ValueError(
            f"{bag}: needs /robot_description, /joint_states and /sim/ground_truth/base"
        )
    return data


def _seconds(stamp) -> float:
    return stamp.sec + 1e-9 * stamp.nanosec


def scenario_of(bag: Path) -> str | None:
    """The scenario a bringup run folder's summary.json names (None when there is none)."""
    summary = Path(bag).resolve().parent / "summary.json"
    if summary.is_file():
        return json.loads(summary.read_text()).get("scenario")
    return None


def render(
    bag: Path, output: Path, scenario: str | None = None, period: float = 0.5, fps: float = 10.0
) -> int:
    """Writes the animation; returns the number of frames."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.animation import FFMpegWriter, PillowWriter
    from matplotlib.collections import LineCollection

    from palm_bringup.graph import scenario_parameters
    from sim_bridge.transforms import LinkTree, compose

    data = read_bag(bag)
    scenario = (
        scenario or scenario_of(bag) or ("corner" if "corner" in data["urdf"][:400] else "platform")
    )
    task = scenario_parameters(scenario, "sim_bridge")
    box_size = (task["box_size_x"], task["box_size_y"], task["box_size_z"])
    tree, boxes = LinkTree(data["urdf"]), collision_boxes(data["urdf"])
    parents = {t.child: (t.parent, (t.translation, t.rotation)) for t in tree.static}
    chain = [(t.parent, t.child) for t in tree.static] + list(tree.moving_pairs)
    start, end = data["base"].times[0], data["base"].times[-1]
    times = np.arange(start, end + 1e-9, period)

    def link_poses(t: float) -> dict[str, tuple]:
        names, positions = data["joints"].at(t)
        xyz, quat = tree.moving(names, positions)
        steps = dict(parents)
        steps.update(
            {
                child: (parent, (xyz[i], quat[i]))
                for i, (parent, child) in enumerate(tree.moving_pairs)
            }
        )
        poses = {tree.root_link: data["base"].at(t)}

        def pose(link: str):
            if link not in poses:
                parent, step = steps[link]
                poses[link] = compose(pose(parent), step)
            return poses[link]

        for link in tree.frames:
            pose(link)
        return poses

    xy = np.array([p[0] for p in data["base"].values] + [p[0] for p in data["box"].values])
    low, high = xy.min(axis=0) - 0.8, xy.max(axis=0) + 0.8
    fig, (top, side) = plt.subplots(2, 1, figsize=(7, 7.5), gridspec_kw={"height_ratios": [1.6, 1]})
    writer = PillowWriter(fps=fps) if output.suffix.lower() == ".gif" else FFMpegWriter(fps=fps)
    if not writer.isAvailable():
        raise ValueError(
            f"no writer for {output.suffix} here (ffmpeg is not installed): write a .gif"
        )
    for ax in (top, side):
        ax.set_aspect("equal")
        ax.grid(alpha=0.3)
    top.set(
        xlim=(low[0], high[0]), ylim=(low[1], high[1]), xlabel="x [m]", ylabel="y [m]", title="top"
    )
    side.set(xlim=(low[0], high[0]), ylim=(0.0, 1.4), xlabel="x [m]", ylabel="z [m]", title="side")
    # one LineCollection per view, updated in place: an artist per edge and clearing the axes
    # each frame made a frame cost 0.25 s
    top_lines, side_lines = LineCollection([], linewidths=1), LineCollection([], linewidths=1)
    top.add_collection(top_lines)
    side.add_collection(side_lines)
    with writer.saving(fig, str(output), dpi=80):
        for t in times:
            poses = link_poses(t)
            shapes = [
                (box_corners(*compose(link_pose, (o_xyz, o_quat)), size), "palm" in link)
                for link, link_pose in poses.items()
                for o_xyz, o_quat, size in boxes.get(link, [])
            ]
            if data["box"].at(t) is not None:
                shapes.append((box_corners(*data["box"].at(t), box_size), None))
            colors = [
                ("tab:brown" if is_palm is None else "tab:red" if is_palm else "tab:blue")
                for _, is_palm in shapes
                for _ in EDGES
            ]
            edges = [corners[[a, b]] for corners, _ in shapes for a, b in EDGES]
            # the kinematic chain as sticks, so links without a box shape (the arms) show too
            sticks = [np.array([poses[parent][0], poses[child][0]]) for parent, child in chain]
            edges = np.array(edges + sticks)
            colors += ["tab:gray"] * len(sticks)
            top_lines.set_segments(edges[:, :, [0, 1]])
            side_lines.set_segments(edges[:, :, [0, 2]])
            top_lines.set_color(colors)
            side_lines.set_color(colors)
            state = data["state"].at(t) or "-"
            fig.suptitle(f"{scenario}   t = {t - start:5.1f} s   state: {state}")
            writer.grab_frame()
    plt.close(fig)
    return len(times)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("bag", type=Path, help="bag folder (or its .mcap file)")
    parser.add_argument(
        "-o", "--output", type=Path, default=Path("trial.gif"), help=".gif (or .mp4 with ffmpeg)"
    )
    parser.add_argument(
        "--scenario", default=None, help="for the box size (default: the run's summary.json)"
    )
    parser.add_argument("--period", type=float, default=0.5, help="sim seconds between frames")
    parser.add_argument(
        "--fps", type=float, default=10.0, help="frames per second of the animation"
    )
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    try:
        frames = render(args.bag, args.output, args.scenario, args.period, args.fps)
    except ValueError as error:
        print(f"bag_render: {error}", file=sys.stderr)
        sys.exit(2)
    print(f"bag_render: {frames} frames to {args.output}")


if __name__ == "__main__":
    main()
