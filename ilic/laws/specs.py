"""Every learning law as a specification a learner state keeps, and back: the one place a law
is written down and rebuilt, so that learning on a rig's logs (``ilic learn-init`` /
``learn-step``) runs the very law a simulated run does, to the last bit.

A specification is a JSON object with ``kind`` (:data:`LAW_KINDS`) and what the law needs
besides the learner's robot, task and target impedance: a constant L (``constant``); γ
(``model_based``: L(q) = γ R J⁺ (M_m + M_E)⁻¹ on the nominal model, no surface model); γ and
the rig's PD gains K_p, K_v (``plant_inversion``); the weights Q, R, S, the PD gains and the
linearisation's settings (``norm_optimal``); Γ_p, Γ_d (``tracking``); nothing (``pd``: the PD
loop alone). Each may carry a Q-filter (``q_cutoff_hz``, ``q_order``) and the lead for a
known delay (``delay_samples``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ilic import _validation as check
from ilic.errors import InputError
from ilic.impedance import TargetImpedance
from ilic.laws.base import UpdateLaw
from ilic.laws.eq16 import LearningLaw, ModelBasedGain
from ilic.laws.norm_optimal import NormOptimalLaw
from ilic.laws.pd_only import PDOnlyLaw
from ilic.laws.plant_inversion import ModelInertia, PlantInversionLaw
from ilic.laws.q_filter import QFilter
from ilic.laws.tracking import TrackingLaw
from ilic.robot import RobotModel
from ilic.sim.setup import FeedbackGains
from ilic.tasks.base import TaskSpace

#: The kinds of law a specification names.
LAW_KINDS = ("constant", "model_based", "plant_inversion", "norm_optimal", "tracking", "pd")


def law_spec(law: UpdateLaw) -> dict[str, Any]:
    """The specification of a law (module docstring); InputError for a law it cannot write
    down (a gain function of q other than the model-based L, a law of the user's, an inertia
    model other than the nominal M(q))."""
    spec: dict[str, Any]
    if isinstance(law, PDOnlyLaw):
        return {"kind": "pd"}
    if isinstance(law, LearningLaw):
        if isinstance(law.gain, ModelBasedGain):
            if law.gain.surface_known:
                raise InputError(
                    "the model-based L(q) here uses a surface model (M_E), which a learner "
                    "state does not hold; build it without an environment"
                )
            spec = {"kind": "model_based", "gamma": law.gain.gamma}
        elif callable(law.gain):
            raise InputError("a learning gain that is a function of q cannot be written down")
        else:
            spec = {"kind": "constant", "L": np.asarray(law.gain).tolist()}
    elif isinstance(law, PlantInversionLaw):
        if not isinstance(law.inertia, ModelInertia):
            raise InputError(
                "the plant-inversion law's inertia model is not the nominal M(q): a learner "
                "state rebuilds M(q) from the URDF only"
            )
        spec = {"kind": "plant_inversion", "rate": law.rate, **_gains(law.gains),
                "contact_stiffness": _stiffness(law.contact_stiffness)}  # fmt: skip
    elif isinstance(law, NormOptimalLaw):
        spec = {
            "kind": "norm_optimal", **_gains(law.gains), "Q": law.error_weight.tolist(),
            "R": law.change_weight.tolist(), "S": np.asarray(law.size_weight).tolist(),
            "contact_stiffness": _stiffness(law.contact_stiffness), "substeps": law.substeps,
            "linearization_cutoff_hz": law.linearization_cutoff_hz,
            "sliding_speed": law.sliding_speed,
        }  # fmt: skip
    elif isinstance(law, TrackingLaw):
        spec = {"kind": "tracking", "proportional": law.proportional.tolist(),
                "derivative": law.derivative.tolist()}  # fmt: skip
    else:
        raise InputError(
            f"a {type(law).__name__} cannot be written into a learner state; laws: "
            f"{', '.join(LAW_KINDS)}"
        )
    q_filter = getattr(law, "q_filter", None)
    if q_filter is not None:
        cutoff = q_filter.cutoff_hz
        spec["q_cutoff_hz"] = list(cutoff) if isinstance(cutoff, tuple) else cutoff
        spec["q_order"] = q_filter.order
    spec["delay_samples"] = int(getattr(law, "delay_samples", 0))
    return spec


def law_from_spec(
    spec: dict[str, Any], robot: RobotModel, task: TaskSpace, impedance: TargetImpedance
) -> UpdateLaw:
    """The law a specification describes, on the learner's robot, task and target; a
    specification that does not fit them (an unknown kind, a missing value, weights that are
    not positive (semi-)definite) is an InputError naming what is wrong."""
    if not isinstance(spec, dict):
        raise InputError(f"a law's specification must be an object, got {spec!r}")
    kind = spec.get("kind")
    if kind not in LAW_KINDS:
        raise InputError(f"unknown learning-law kind {kind!r}; kinds: {', '.join(LAW_KINDS)}")
    if kind == "pd":
        return PDOnlyLaw()
    q_filter = _q_filter(spec)
    delay = int(spec.get("delay_samples", 0))
    n, m = robot.nv, task.dim
    if kind == "constant":
        return LearningLaw(_array(spec, "L", kind), q_filter, delay)
    if kind == "model_based":
        gain = ModelBasedGain(task, impedance, None, float(_value(spec, "gamma", kind)))
        return LearningLaw(gain, q_filter, delay)
    if kind == "tracking":
        return TrackingLaw(_array(spec, "proportional", kind), _array(spec, "derivative", kind),
                           task, q_filter, delay)  # fmt: skip
    gains = FeedbackGains(_array(spec, "Kp", kind), _array(spec, "Kv", kind))
    if gains.dim != n:
        raise InputError(f"the law's K_p and K_v are {gains.dim}x{gains.dim}, the robot has {n}")
    stiffness = _stiffness_from(spec.get("contact_stiffness", "estimate"), m)
    if kind == "plant_inversion":
        return PlantInversionLaw(impedance, gains, task, ModelInertia(robot.model),
                                 float(_value(spec, "rate", kind)), stiffness, q_filter,
                                 delay)  # fmt: skip
    return NormOptimalLaw(
        impedance, gains, task, _array(spec, "Q", kind), _array(spec, "R", kind),
        np.asarray(spec.get("S", 0.0), dtype=float), stiffness, int(spec.get("substeps", 2)),
        float(spec.get("linearization_cutoff_hz", 10.0)), q_filter, delay,
        sliding_speed=float(spec.get("sliding_speed", 0.01)),
    )  # fmt: skip


def _gains(gains: FeedbackGains) -> dict[str, Any]:
    return {"Kp": gains.stiffness.tolist(), "Kv": gains.damping.tolist()}


def _stiffness(value: Any) -> Any:
    return value if value is None or isinstance(value, str) else np.asarray(value).tolist()


def _stiffness_from(value: Any, m: int) -> Any:
    if value is None or (isinstance(value, str) and value == "estimate"):
        return value
    return check.square_matrix(value, m, "contact_stiffness")


def _value(spec: dict[str, Any], key: str, kind: str) -> Any:
    if key not in spec:
        raise InputError(f"a {kind} law needs {key!r}, which its specification lacks")
    return spec[key]


def _array(spec: dict[str, Any], key: str, kind: str) -> np.ndarray:
    return check.finite_array(_value(spec, key, kind), f"the {kind} law's {key}")


def _q_filter(spec: dict[str, Any]) -> QFilter | None:
    cutoff = spec.get("q_cutoff_hz")
    if not cutoff:
        return None
    return QFilter(tuple(cutoff) if isinstance(cutoff, list) else cutoff,
                   order=int(spec.get("q_order", 4)))  # fmt: skip
