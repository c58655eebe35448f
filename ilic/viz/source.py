"""What a scene shows: a history read for viewing, the robot it was recorded on, and the
trials chosen from it."""

from __future__ import annotations

import os
import zipfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Literal

import numpy as np

from ilic.errors import HistoryError, InputError, JointNotFoundError
from ilic.io.files import check_regular_file
from ilic.io.history import History
from ilic.robot import BUNDLED_ROBOTS, RobotModel, example_robot_names, load_robot

Layout = Literal["sequence", "side-by-side"]

#: Side-by-side layouts show at most this many arms.
MAX_SIDE_BY_SIDE = 6


def load_history(path: str | os.PathLike) -> History:
    """Read a history for viewing (read only); a missing or damaged file is a HistoryError."""
    if not isinstance(path, str | os.PathLike):
        raise InputError(f"path: a history's path must be a path, got {type(path).__name__} "
                         f"{path!r}")  # fmt: skip
    path = Path(path)
    try:
        history = History.load(path)
    except HistoryError:
        raise
    except (KeyError, TypeError, ValueError, OSError, zipfile.BadZipFile) as e:
        raise HistoryError(f"{path} is not a readable ilic history: {type(e).__name__}: {e}") from e
    if "time" not in history.reference:
        raise HistoryError(f"{path} is not an ilic history: no reference time")
    return history


def _check_history(history: object) -> None:
    if not isinstance(history, History):
        raise InputError(f"history must be an ilic History (ilic.io.History.load(path)), got "
                         f"{type(history).__name__} {history!r:.60}")  # fmt: skip


def robot_for_history(
    history: History, robot: str | os.PathLike | RobotModel | None = None, *, label: str = ""
) -> RobotModel:
    """The robot a history was recorded on, checked against the history.

    Without ``robot`` it is loaded from the history's metadata (by name for the bundled and
    example-robot-data robots, else from the URDF path it names). A given ``robot`` (name,
    URDF path or RobotModel) must have the history's joints, or a HistoryError says which
    robot the history belongs to. ``label`` names the history in messages.
    """
    _check_history(history)
    meta = history.metadata
    label = label or "the history"
    recorded = meta.get("robot")
    joints = meta.get("joint_names")
    if not recorded or not isinstance(joints, list):
        raise HistoryError(f"{label} does not name its robot and joints in its metadata")
    locked = meta.get("locked_joints") or {}
    described = f"robot {recorded!r} ({len(joints)} joints: {', '.join(joints)})"
    if robot is None:
        model = _robot_from_metadata(meta, locked, label)
    elif isinstance(robot, RobotModel):
        model = robot
    else:
        try:
            model = load_robot(robot, locked_joints=locked)
        except JointNotFoundError:
            model = load_robot(robot)
    if model.joint_names != joints:
        raise HistoryError(
            f"{label} was recorded on {described}, not on robot {model.name!r} "
            f"({model.nq} joints: {', '.join(model.joint_names)})"
        )
    if history.trials and history.trials[0].q.shape[1] != model.nq:
        raise HistoryError(
            f"{label} has q of width {history.trials[0].q.shape[1]}, robot {model.name!r} has "
            f"{model.nq} joints"
        )
    return model


def _robot_from_metadata(meta: dict[str, Any], locked: dict[str, float], label: str):
    name = str(meta["robot"])
    urdf = Path(meta["urdf"]) if meta.get("urdf") else None
    known = name in BUNDLED_ROBOTS or name in example_robot_names()
    if known:
        model = load_robot(name, locked_joints=locked)
        if urdf is None or not urdf.is_file() or _same_file(urdf, model.urdf_path):
            return model
    if urdf is not None and os.path.lexists(urdf):
        check_regular_file(urdf, f"{label}'s URDF", HistoryError, factor=1)
        model = load_robot(urdf, locked_joints=locked)
        if not known and model.name != name:
            raise HistoryError(f"{label} was recorded on robot {name!r}, its URDF {urdf} "
                               f"describes robot {model.name!r}")  # fmt: skip
        return model
    raise HistoryError(
        f"{label} was recorded on robot {name!r} from {urdf}, which does not exist here; "
        "give the robot (a name or a URDF path)"
    )


def _same_file(a: Path, b: Path | None) -> bool:
    try:
        return b is not None and os.path.samefile(a, b)
    except OSError:
        return False


def select_trials(
    history: History, trials: Sequence[int] | None, layout: Layout = "sequence"
) -> list[int]:
    """Trial indices to show (negative ones count from the end); all by default in a
    sequence, the first and the last side by side."""
    _check_history(history)
    count = len(history)
    if count == 0:
        raise HistoryError("the history has no trials to show")
    if trials is None:
        chosen = list(range(count)) if layout == "sequence" else sorted({0, count - 1})
    else:
        chosen = []
        for k in trials:
            if isinstance(k, bool) or not isinstance(k, int | np.integer):
                raise InputError(f"trials must be integers, got {k!r}")
            if not -count <= int(k) < count:
                raise InputError(
                    f"trial {int(k)} does not exist: the history has trials 0..{count - 1}"
                )
            chosen.append(int(k) % count)
        if not chosen:
            raise InputError("trials must name at least one trial")
    if layout == "side-by-side" and len(chosen) > MAX_SIDE_BY_SIDE:
        raise InputError(f"side by side shows at most {MAX_SIDE_BY_SIDE} trials, got {len(chosen)}")
    return chosen
