"""ilic: iterative learning impedance control of robot arms (Wang & Cheah).

A robot repeats a task; a joint PD loop (eq. 7) plus a learned feedforward drives it; after
each trial the impedance error (eq. 13) updates the feedforward (eq. 16) until the arm
behaves like the target impedance (eq. 9). The package's layout is in docs/architecture.md.

The names below load on first use (lazy loading as in Scientific Python's SPEC 1), so
``import ilic`` and ``ilic --help`` do not pay for Pinocchio until the API is used.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__version__ = "0.3.0"

#: Public name → the module that defines it.
_EXPORTS = {
    "Actuators": "ilic.sim",
    "CompliantSurface": "ilic.environments",
    "DivergenceError": "ilic.errors",
    "Environment": "ilic.environments",
    "FeedbackGains": "ilic.sim",
    "FrameNotFoundError": "ilic.errors",
    "FramePose": "ilic.tasks",
    "FramePosition": "ilic.tasks",
    "FreeSpace": "ilic.environments",
    "History": "ilic.io",
    "HistoryError": "ilic.errors",
    "IlicError": "ilic.errors",
    "InertialDifferences": "ilic.sim",
    "InputError": "ilic.errors",
    "InverseKinematicsError": "ilic.errors",
    "JointFriction": "ilic.sim",
    "JointNotFoundError": "ilic.errors",
    "JointSpace": "ilic.tasks",
    "Learner": "ilic.learner",
    "LearningLaw": "ilic.laws",
    "LinkDifference": "ilic.sim",
    "LogError": "ilic.errors",
    "MeasuredTrial": "ilic.laws",
    "Measurement": "ilic.laws",
    "ModelBasedGain": "ilic.laws",
    "NormOptimalLaw": "ilic.laws",
    "PDOnlyLaw": "ilic.laws",
    "Payload": "ilic.sim",
    "Perturbations": "ilic.sim",
    "Plant": "ilic.sim",
    "PlantInversionLaw": "ilic.laws",
    "QFilter": "ilic.laws",
    "RobotModel": "ilic.robot",
    "RobotNotFoundError": "ilic.errors",
    "Sensing": "ilic.sim",
    "Setup": "ilic.sim",
    "TargetImpedance": "ilic.impedance",
    "TaskSpace": "ilic.tasks",
    "TrackingLaw": "ilic.laws",
    "TrajectoryError": "ilic.errors",
    "TrialLog": "ilic.io",
    "TrialRecord": "ilic.sim",
    "TrialSettings": "ilic.sim",
    "UpdateLaw": "ilic.laws",
    "UrdfError": "ilic.errors",
    "UserEnvironment": "ilic.environments",
    "ViewerError": "ilic.errors",
    "ideal_response": "ilic.sim",
    "learn": "ilic.learning",
    "learn_many": "ilic.learning",
    "load_robot": "ilic.robot",
    "make_task_space": "ilic.tasks",
    "run_trial": "ilic.sim",
    "run_trials": "ilic.sim",
}

__all__ = [
    "Actuators",
    "CompliantSurface",
    "DivergenceError",
    "Environment",
    "FeedbackGains",
    "FrameNotFoundError",
    "FramePose",
    "FramePosition",
    "FreeSpace",
    "History",
    "HistoryError",
    "IlicError",
    "InertialDifferences",
    "InputError",
    "InverseKinematicsError",
    "JointFriction",
    "JointNotFoundError",
    "JointSpace",
    "Learner",
    "LearningLaw",
    "LinkDifference",
    "LogError",
    "MeasuredTrial",
    "Measurement",
    "ModelBasedGain",
    "NormOptimalLaw",
    "PDOnlyLaw",
    "Payload",
    "Perturbations",
    "Plant",
    "PlantInversionLaw",
    "QFilter",
    "RobotModel",
    "RobotNotFoundError",
    "Sensing",
    "Setup",
    "TargetImpedance",
    "TaskSpace",
    "TrackingLaw",
    "TrajectoryError",
    "TrialLog",
    "TrialRecord",
    "TrialSettings",
    "UpdateLaw",
    "UrdfError",
    "UserEnvironment",
    "ViewerError",
    "ideal_response",
    "learn",
    "learn_many",
    "load_robot",
    "make_task_space",
    "run_trial",
    "run_trials",
]


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        value = getattr(importlib.import_module(_EXPORTS[name]), name)
        globals()[name] = value  # later lookups skip this function
        return value
    raise AttributeError(f"module 'ilic' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *_EXPORTS])


if TYPE_CHECKING:  # the same names, for type checkers and editors
    from ilic.environments import CompliantSurface, Environment, FreeSpace, UserEnvironment
    from ilic.errors import (
        DivergenceError,
        FrameNotFoundError,
        HistoryError,
        IlicError,
        InputError,
        InverseKinematicsError,
        JointNotFoundError,
        LogError,
        RobotNotFoundError,
        TrajectoryError,
        UrdfError,
        ViewerError,
    )
    from ilic.impedance import TargetImpedance
    from ilic.io import History, TrialLog
    from ilic.laws import (
        LearningLaw,
        MeasuredTrial,
        Measurement,
        ModelBasedGain,
        NormOptimalLaw,
        PDOnlyLaw,
        PlantInversionLaw,
        QFilter,
        TrackingLaw,
        UpdateLaw,
    )
    from ilic.learner import Learner
    from ilic.learning import learn, learn_many
    from ilic.robot import RobotModel, load_robot
    from ilic.sim import (
        Actuators,
        FeedbackGains,
        InertialDifferences,
        JointFriction,
        LinkDifference,
        Payload,
        Perturbations,
        Plant,
        Sensing,
        Setup,
        TrialRecord,
        TrialSettings,
        ideal_response,
        run_trial,
        run_trials,
    )
    from ilic.tasks import FramePose, FramePosition, JointSpace, TaskSpace, make_task_space
