"""Joints (with the URDF's position, velocity and effort limits), frames (with their
positions) and masses of a robot, with the URDF checks.

Usage: ``ilic robot-info NAME|PATH [--q neutral|POSTURE|q1,q2,...]``.
"""

from __future__ import annotations

import argparse
import math
from typing import Any

import numpy as np

from ilic.cli.common import (
    EXIT_OK,
    BadInput,
    check_outputs,
    command_parser,
    print_json,
    robot_input,
)

NAME = "robot-info"


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``ilic robot-info``."""
    parser = command_parser(subparsers, NAME, __doc__)
    parser.add_argument("robot", help="tt3000, an example-robot-data name, or a URDF path")
    parser.add_argument("--lock", default="", help="comma-separated joints to lock")
    parser.add_argument(
        "--q",
        default="neutral",
        help="configuration of the frame positions: neutral, a posture of the robot's SRDF, "
        "or one value per joint [rad | m]",
    )
    parser.add_argument("--json", action="store_true", help="print JSON")
    return parser


def configuration(robot, text: str) -> np.ndarray:
    """``--q``: ``neutral``, a named posture, or comma-separated joint values."""
    if text == "neutral" or text in robot.postures:
        return robot.posture(text)
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        known = ", ".join(["neutral", *robot.postures])
        raise BadInput(
            f"--q must be a posture ({known}) or {robot.nv} comma-separated values, got {text!r}"
        ) from None
    if len(values) != robot.nv:
        raise BadInput(f"--q needs {robot.nv} values (one per joint), got {len(values)}")
    from ilic._validation import MAX_MAGNITUDE

    far = robot.far_outside_range(np.atleast_2d(np.asarray(values, dtype=float)))
    huge = next((v for v in values if abs(v) > MAX_MAGNITUDE), None)
    if far is not None or huge is not None:
        j = far[1] if far is not None else values.index(huge)
        joint = robot.joint_names[j]
        lower, upper = robot.lower_limits[j], robot.upper_limits[j]
        raise BadInput(f"--q: {joint} = {values[j]:.6g} is far outside {joint}'s range "
                       f"[{lower:.6g}, {upper:.6g}] (the URDF's limits)")  # fmt: skip
    return robot.configuration(values, "--q")


def _finite_or_none(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


def run(args: argparse.Namespace) -> int:
    """Run ``ilic robot-info`` with parsed arguments."""
    import pinocchio as pin

    from ilic.robot import load_robot
    from ilic.sim.compiled import UNAVAILABLE

    check_outputs({"robot": robot_input(args.robot)}, {})
    locked = [j for j in args.lock.split(",") if j]
    robot = load_robot(args.robot, locked_joints=locked)
    q = configuration(robot, args.q)
    report = robot.report
    model = robot.model
    joints = []
    for index in range(1, model.njoints):
        joint = model.joints[index]
        name = model.names[index]
        info = next((j for j in report.joints if j.name == name), None)
        prismatic = info.type == "prismatic" if info else "P" in joint.shortname()
        joints.append({
            "name": name,
            "type": info.type if info else joint.shortname(),
            "axis": list(info.axis) if info else None,
            "unit": "m" if prismatic else "rad",
            "lower": _finite_or_none(model.lowerPositionLimit[joint.idx_q]),
            "upper": _finite_or_none(model.upperPositionLimit[joint.idx_q]),
            "effort": float(model.effortLimit[joint.idx_v]),
            "effort_unit": "N" if prismatic else "N m",
            "velocity": _finite_or_none(model.velocityLimit[joint.idx_v]),
            "velocity_unit": "m/s" if prismatic else "rad/s",
            "q": float(q[joint.idx_q]),
        })  # fmt: skip
    positions = robot.frame_positions(q)
    kinds = {
        pin.FrameType.BODY: "body",
        pin.FrameType.JOINT: "joint",
        pin.FrameType.FIXED_JOINT: "fixed",
        pin.FrameType.OP_FRAME: "op",
        pin.FrameType.SENSOR: "sensor",
    }
    frames = [
        {
            "name": frame.name,
            "type": kinds.get(frame.type, str(frame.type)),
            "parent_joint": model.names[frame.parentJoint],
            "position": positions[i].tolist(),
        }
        for i, frame in enumerate(model.frames)
    ]
    masses = [{"link": link.name, "mass": link.mass} for link in report.links]
    summary = {
        "robot": robot.name,
        "urdf": str(robot.urdf_path),
        "nq": robot.nq,
        "locked_joints": locked,
        "continuous_joints": list(robot.continuous_joints),
        "postures": list(robot.postures),
        "configuration": args.q,
        "q": q.tolist(),
        "joints": joints,
        "frames": frames,
        "frame_position_unit": "m",
        "masses": masses,
        "total_mass": float(sum(m["mass"] or 0.0 for m in masses)),
        "errors": list(report.errors),
        "warnings": list(report.warnings),
        "trial_loop": "compiled" if UNAVAILABLE is None else "reference",
        "trial_loop_note": UNAVAILABLE,
    }
    if args.json:
        print_json(summary)
        return EXIT_OK
    _print_info(robot, summary, locked)
    return EXIT_OK


def _print_info(robot, summary: dict[str, Any], locked: list[str]) -> None:
    print(f"robot {robot.name}  ({robot.urdf_path})")
    print(f"{robot.nq} movable joints" + (f", locked: {', '.join(locked)}" if locked else ""))
    if robot.continuous_joints:
        print(f"continuous (unbounded angle): {', '.join(robot.continuous_joints)}")
    if robot.postures:
        print(f"postures (SRDF): {', '.join(robot.postures)}")
    print(f"\n{'joint':<32}{'type':<12}{'axis':<14}{'unit':<6}{'lower':>10}{'upper':>10}"
          f"{'velocity':>10}{'effort [N m | N]':>18}{'q':>10}")  # fmt: skip
    for j in summary["joints"]:
        axis = " ".join(f"{a:g}" for a in j["axis"]) if j["axis"] else "-"
        lower = "-inf" if j["lower"] is None else format(j["lower"], ".4g")
        upper = "inf" if j["upper"] is None else format(j["upper"], ".4g")
        velocity = "-" if j["velocity"] is None else format(j["velocity"], ".4g")
        print(f"{j['name']:<32}{j['type']:<12}{axis:<14}{j['unit']:<6}{lower:>10}{upper:>10}"
              f"{velocity:>10}{j['effort']:>18.4g}{j['q']:>10.4g}")  # fmt: skip
    print("(limits as the URDF declares them: velocity [rad/s | m/s]; learn-init's and the "
          "experiment files' [limits] keep a share of the effort: docs/limits.md)")
    print(f"\n{'link':<32}{'mass [kg]':>10}")
    for m in summary["masses"]:
        print(f"{m['link']:<32}{'-' if m['mass'] is None else format(m['mass'], '.4g'):>10}")
    print(f"{'total':<32}{summary['total_mass']:>10.4g}")
    print(f"\nframes at q = {summary['configuration']} (world positions)")
    print(f"{'frame':<36}{'type':<8}{'parent joint':<28}{'x [m]':>10}{'y [m]':>10}{'z [m]':>10}")
    for frame in summary["frames"]:
        x, y, z = frame["position"]
        print(f"{frame['name']:<36}{frame['type']:<8}{frame['parent_joint']:<28}"
              f"{x:>10.4f}{y:>10.4f}{z:>10.4f}")  # fmt: skip
    for warning in summary["warnings"]:
        print(f"warning: {warning}")
    print("URDF checks: ok" if robot.report.ok else "URDF checks: FAILED")
    note = summary["trial_loop_note"]
    loop = "compiled" if note is None else f"reference (the compiled loop: {note})"
    print(f"trial loop: {loop}")
