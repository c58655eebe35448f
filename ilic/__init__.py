"""ilic: iterative learning impedance control of robot arms (Wang & Cheah).

A robot repeats a task; a joint PD loop (eq. 7) plus a learned feedforward
drives it; after each trial the impedance error (eq. 13) updates the
feedforward (eq. 16) until the arm behaves like the target impedance (eq. 9).
"""

from ilic.environment import CompliantSurface, FreeSpace, UserEnvironment
from ilic.errors import (
    DivergenceError,
    FrameNotFoundError,
    HistoryError,
    IlicError,
    InputError,
    InverseKinematicsError,
    JointNotFoundError,
    RobotNotFoundError,
    TrajectoryError,
    UrdfError,
)
from ilic.ideal_response import ideal_response
from ilic.impedance import TargetImpedance
from ilic.learning import LearningLaw, QFilter, learn
from ilic.plant_inversion import PlantInversionLaw
from ilic.records import History, TrialRecord
from ilic.robot import RobotModel, load_robot
from ilic.setup import FeedbackGains, Setup, TrialSettings
from ilic.simulator import run_trial
from ilic.task_space import FramePose, FramePosition, JointSpace, TaskSpace, make_task_space

__version__ = "0.1.0"

__all__ = [
    "CompliantSurface",
    "FeedbackGains",
    "FreeSpace",
    "History",
    "LearningLaw",
    "PlantInversionLaw",
    "QFilter",
    "Setup",
    "TargetImpedance",
    "TrialRecord",
    "TrialSettings",
    "UserEnvironment",
    "ideal_response",
    "learn",
    "run_trial",
    "DivergenceError",
    "FramePose",
    "FramePosition",
    "FrameNotFoundError",
    "HistoryError",
    "IlicError",
    "InputError",
    "InverseKinematicsError",
    "JointNotFoundError",
    "JointSpace",
    "RobotModel",
    "RobotNotFoundError",
    "TaskSpace",
    "TrajectoryError",
    "UrdfError",
    "load_robot",
    "make_task_space",
]
