"""Exceptions raised by ilic: one base class, one subclass per failure mode."""

from __future__ import annotations


class IlicError(Exception):
    """Base class of every error ilic raises on purpose."""


class InputError(IlicError, ValueError):
    """An argument has the wrong shape, type, range, or is not finite."""


class RobotNotFoundError(IlicError, LookupError):
    """A robot name is neither bundled, nor in example-robot-data, nor a file."""


class UrdfError(IlicError):
    """A URDF file is missing, malformed, or describes meaningless dynamics."""


class UnsupportedRobotError(IlicError):
    """A robot ilic cannot model as a fixed-base arm of independent joints: a floating base,
    an unlocked mimic joint, a joint that moves no mass."""


class ExperimentFileError(IlicError):
    """An experiment file (TOML) is malformed, has an unknown key, a wrong type or a missing
    field; the message names the key and its line."""


class BagError(IlicError):
    """A ROS 2 bag or MCAP file cannot be read as a trial log (missing topic, joint names
    that do not match the robot, too few messages)."""


class FrameNotFoundError(IlicError, LookupError):
    """A frame name does not exist in the robot model."""


class JointNotFoundError(IlicError, LookupError):
    """A joint name does not exist in the robot model."""


class TrajectoryError(IlicError):
    """A reference trajectory is invalid for the trial (too short, wrong start, ...)."""


class InverseKinematicsError(IlicError):
    """Inverse kinematics did not converge."""


class DivergenceError(IlicError):
    """A simulated trial diverged (non-finite or runaway state)."""


class MujocoError(IlicError):
    """MuJoCo cannot build or run the plant: a URDF it cannot compile, a mesh it cannot read,
    a contact frame without geometry, a surface or a plant difference it cannot express."""


class LimitError(IlicError):
    """The predicted trial would cross a limit the arm tolerates (effort, torque rate, contact
    force, joint range, feedforward step): the feedforward is not handed over. The command line
    exits 1 (a check fails). ``history``: the finished trials, where :func:`ilic.learn` stopped
    (None elsewhere)."""

    history: object = None


class HistoryError(IlicError):
    """A learning history file is missing, truncated, or does not match the setup."""


class LogError(IlicError):
    """A trial log is malformed or does not match the learner."""


class ViewerError(IlicError):
    """The Meshcat viewer cannot start: the port is in use, or the server failed."""


class BudgetError(InputError):
    """An input would need more memory than the stated budget
    (:data:`ilic._validation.MEMORY_BUDGET_VARIABLE`)."""


class OutputError(IlicError, OSError):
    """An output path cannot be written, or it is one of the command's own inputs."""


class LockError(IlicError):
    """A file is locked by another process (e.g. a learner state that another step updates)."""


class Interrupted(KeyboardInterrupt):
    """A run stopped by a signal (SIGINT, SIGTERM or SIGHUP), a KeyboardInterrupt like Ctrl-C.

    ``signal_number`` is the signal; ``saved`` says what the run kept on disk before it
    stopped (set by :func:`ilic.learn` and :func:`ilic.learn_many`), or is None.
    """

    def __init__(self, signal_number: int, saved: str | None = None) -> None:
        super().__init__(signal_number)
        self.signal_number = signal_number
        self.saved = saved


class SweepError(IlicError):
    """A sweep file (TOML) is malformed, an axis names a field the experiment does not have
    or has no values, or a results file holds another sweep's points."""


class ClusterError(IlicError):
    """A Dask cluster cannot run a sweep: no scheduler answers at the address, or its workers
    cannot import ilic."""


class SafeguardWarning(UserWarning):
    """The learner's safeguard acted: learning grew, and it returned to the best trial's
    feedforward at a reduced learning rate (:mod:`ilic.laws.safeguard`)."""
