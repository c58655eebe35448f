"""Where ``learn-step`` reads a trial from: a CSV log, or a ROS 2 bag / MCAP file with the
joint-state and wrench topics (:mod:`ilic.io.bags`)."""

from __future__ import annotations

import argparse

from ilic.cli.common import BadInput


def add_log_options(parser: argparse.ArgumentParser) -> None:
    """The bag options of ``--log``."""
    parser.add_argument("--joint-states", metavar="TOPIC", default=None,
                        help="with a bag or MCAP --log: the JointState topic")  # fmt: skip
    parser.add_argument("--wrench", metavar="TOPIC", default=None,
                        help="with a bag or MCAP --log: the geometry_msgs/WrenchStamped topic "
                        "(the wrench the environment exerts on the robot)")  # fmt: skip
    parser.add_argument("--wrench-frame", metavar="FRAME", default=None,
                        help="the robot-model frame of the wrench (default: its header's "
                        "frame_id)")  # fmt: skip
    parser.add_argument("--start", type=float, default=None,
                        help="with a bag: the trial's t = 0, in seconds after the first joint "
                        "state")  # fmt: skip


def read_trial_log(args: argparse.Namespace, learner):
    """The trial log of ``--log``: a CSV file, or a bag on the learner's grid. A bag carries
    no feedforward: its trial is taken to have applied the learner's current one (the
    m_k that the last ``learn-step`` wrote)."""
    from ilic.io.bags import is_bag, read_bag_log
    from ilic.io.logs import read_log

    bag_options = [o for o, v in (("--joint-states", args.joint_states), ("--wrench",
                   args.wrench), ("--wrench-frame", args.wrench_frame),
                   ("--start", args.start is not None)) if v]  # fmt: skip
    if not is_bag(args.log):
        if bag_options:
            raise BadInput(f"{', '.join(bag_options)} need a bag or MCAP --log, got {args.log}")
        return read_log(args.log, learner.robot.joint_names, learner.task.axis_names)
    if args.joint_states is None or args.wrench is None:
        raise BadInput("a bag or MCAP --log needs --joint-states TOPIC and --wrench TOPIC")
    return read_bag_log(
        args.log, learner.task, learner.time, joint_states=args.joint_states,
        wrench=args.wrench, wrench_frame=args.wrench_frame,
        start=0.0 if args.start is None else args.start,
        feedforward=learner.feedforward,
    )  # fmt: skip
