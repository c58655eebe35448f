"""The plant spec (ilic.sim.plant): defaults from the URDF, what Setup and the history record
about it, and the exact error for every bad input (a name that does not exist, negative
friction or mass, a delay that is not a whole number of samples, a saturation below gravity,
friction too stiff for the integrator, a frictional surface whose tangent mixes units)."""

from __future__ import annotations

import json
import re
from dataclasses import replace

import numpy as np
import pytest

import ilic
from ilic.environments.compliant_surface import CompliantSurface
from ilic.errors import FrameNotFoundError, InputError, JointNotFoundError
from ilic.impedance import TargetImpedance
from ilic.learning import new_history
from ilic.reference import paper_reference
from ilic.sim.plant import (
    Actuators,
    InertialDifferences,
    JointFriction,
    LinkDifference,
    Payload,
    Plant,
    resolve_plant,
)
from ilic.sim.setup import FeedbackGains, Setup, TrialSettings

GAINS = FeedbackGains([20000.0, 60.0, 12.0], [400.0, 12.0, 2.5])
IMPEDANCE = TargetImpedance([50.0, 40.0, 40.0], [200.0, 200.0, 200.0], [800.0, 1000.0, 1000.0])


def make_setup(robot, plant=None, environment=None, substeps=2) -> Setup:
    return Setup(
        robot=robot, task=ilic.JointSpace(robot), impedance=IMPEDANCE, gains=GAINS,
        joint_reference=paper_reference(244.0), settings=TrialSettings(244.0, 600, substeps),
        environment=environment, plant=plant,
    )  # fmt: skip


@pytest.fixture(scope="module")
def urdf_with_dynamics(tmp_path_factory):
    """The TT3000 with <dynamics damping friction> on joints 2 and 3."""
    text = ilic.load_robot("tt3000").urdf_path.read_text()
    for joint, damping, friction in (("joint2", 1.5, 4.0), ("joint3", 0.5, 2.0)):
        head = f'<joint name="{joint}" type="revolute">'
        start = text.index(head)
        end = text.index("</joint>", start)
        block = text[start:end] + f'<dynamics damping="{damping}" friction="{friction}"/>'
        text = text[:start] + block + text[end:]
    path = tmp_path_factory.mktemp("urdf") / "tt3000_dynamics.urdf"
    path.write_text(text)
    return ilic.load_robot(path)


def test_the_ideal_plant_is_the_model(tt3000) -> None:
    setup = make_setup(tt3000)
    plant = setup.plant_model
    assert plant.model is tt3000.model
    assert not plant.friction_on and not plant.saturation_on and plant.delay == 0
    assert setup.describe()["plant"] == {
        "label": "ideal", "engine": {"engine": "ilic"}, "differences": [], "inertia": {},
        "friction": None,
        "actuators": {"effort_limit": [None, None, None], "delay_samples": 0, "delay_s": 0.0},
    }  # fmt: skip
    # Plant() with no part is the model too
    assert resolve_plant(Plant(), tt3000).differences == []


def test_friction_and_limits_default_to_the_urdf(urdf_with_dynamics) -> None:
    robot = urdf_with_dynamics
    np.testing.assert_array_equal(robot.joint_friction, [0.0, 4.0, 2.0])
    np.testing.assert_array_equal(robot.joint_damping, [0.0, 1.5, 0.5])
    np.testing.assert_array_equal(robot.effort_limits, [2000.0, 300.0, 150.0])
    plant = resolve_plant(Plant(friction=JointFriction(), actuators=Actuators()), robot)
    np.testing.assert_array_equal(plant.coulomb, [0.0, 4.0, 2.0])
    np.testing.assert_array_equal(plant.viscous, [0.0, 1.5, 0.5])
    np.testing.assert_array_equal(plant.effort_limit, [2000.0, 300.0, 150.0])
    # a mapping overrides the named joints only; a number applies to every joint
    given = JointFriction(coulomb={"joint3": 7.0}, viscous=0.25, smoothing_speed={"joint1": 0.02})
    plant = resolve_plant(Plant(friction=given, actuators=Actuators(None)), robot)
    np.testing.assert_array_equal(plant.coulomb, [0.0, 4.0, 7.0])
    np.testing.assert_array_equal(plant.viscous, [0.25, 0.25, 0.25])
    np.testing.assert_array_equal(plant.smoothing_speed, [0.02, 0.01, 0.01])
    assert not plant.saturation_on
    # the nominal model keeps no friction: Pinocchio's ABA ignores model.friction/damping
    q, v = np.array([-0.01, 2.3, 1.6]), np.array([0.1, 1.0, -1.0])
    np.testing.assert_array_equal(
        robot.forward_dynamics(q, v, np.zeros(3)),
        ilic.load_robot("tt3000").forward_dynamics(q, v, np.zeros(3)),
    )


def test_the_history_says_which_differences_were_on(tt3000) -> None:
    plant = Plant(
        InertialDifferences((LinkDifference("link3", 1.1, [0.01, 0.0, 0.0]),),
                            Payload("ball_tip", 0.3)),
        JointFriction([40.0, 6.0, 3.0], [150.0, 2.0, 1.0], [0.005, 0.01, 0.02]),
        Actuators([500.0, 300.0, 150.0], delay=2),
        label="test",
    )  # fmt: skip
    surface = CompliantSurface([1.0, 0.0, 0.0], -0.01, 3000.0, damping=900.0, hunt_crossley=True)
    setup = make_setup(tt3000, plant, surface)
    history = new_history(setup, ilic.LearningLaw(np.eye(3)))
    described = history.metadata["plant"]
    assert described["label"] == "test"
    assert described["differences"] == [
        "link_inertia", "payload", "joint_friction", "saturation", "delay", "surface_damping",
        "hunt_crossley",
    ]  # fmt: skip
    link = described["inertia"]["links"][0]
    assert link["link"] == "link3" and link["nominal_mass"] == 5.0
    assert link["plant_mass"] == pytest.approx(5.5)
    assert described["inertia"]["payload"]["mass"] == 0.3
    assert described["friction"]["coulomb"] == [40.0, 6.0, 3.0]
    assert described["actuators"] == {"effort_limit": [500.0, 300.0, 150.0], "delay_samples": 2,
                                      "delay_s": pytest.approx(2 / 244.0)}  # fmt: skip
    assert history.metadata["environment_spec"]["hunt_crossley"] is True


@pytest.mark.parametrize(
    ("make", "error", "message"),
    [
        (lambda: Plant(InertialDifferences((LinkDifference("link9"),))), FrameNotFoundError,
         "plant.inertia.links names link 'link9', which robot 'tt3000' does not have or which is "
         "fixed to the world; links: carriage, link2, link3, force_sensor, ball_tip"),
        (lambda: Plant(InertialDifferences((LinkDifference("base"),))), FrameNotFoundError,
         "plant.inertia.links names link 'base', which robot 'tt3000' does not have or which is "
         "fixed to the world; links: carriage, link2, link3, force_sensor, ball_tip"),
        (lambda: Plant(InertialDifferences(payload=Payload("gripper", 1.0))), FrameNotFoundError,
         "plant.inertia.payload.frame 'gripper' is not a frame of robot 'tt3000'; frames: "
         "universe, base, joint1, carriage, joint2, link2, joint3, link3, force_sensor_mount, "
         "force_sensor, ball_tip_mount, ball_tip"),
        (lambda: Plant(InertialDifferences(payload=Payload("base", 1.0))), InputError,
         "plant.inertia.payload.frame 'base' is fixed to the world: a payload there does not "
         "load the arm"),
        (lambda: Plant(friction=JointFriction(coulomb={"joint4": 1.0})), JointNotFoundError,
         "plant.friction.coulomb names joint 'joint4', which robot 'tt3000' does not have; "
         "joints: joint1, joint2, joint3"),
        (lambda: Plant(actuators=Actuators({"elbow": 10.0})), JointNotFoundError,
         "plant.actuators.effort_limit names joint 'elbow', which robot 'tt3000' does not have; "
         "joints: joint1, joint2, joint3"),
        (lambda: Plant(friction=JointFriction(coulomb=[1.0, 2.0])), InputError,
         "plant.friction.coulomb must have one value per joint (3 for robot 'tt3000'), got 2"),
        (lambda: Plant(actuators=Actuators([200.0, 300.0, 150.0])), InputError,
         "plant.actuators.effort_limit of joint1 is 200, below the gravity torque 294.3 at the "
         "reference's start q_d(0): the arm cannot hold itself"),
        (lambda: Plant(InertialDifferences(payload=Payload("ball_tip", 10.0)),
                       actuators=Actuators([300.0, 300.0, 150.0])), InputError,
         "plant.actuators.effort_limit of joint1 is 300, below the gravity torque 392.4 at the "
         "reference's start q_d(0): the arm cannot hold itself"),
        (lambda: Plant(friction=JointFriction([40.0, 6.0, 3.0], smoothing_speed=0.001)),
         InputError,
         "plant.friction.smoothing_speed of joint1 (0.001) makes friction too stiff for the "
         "integrator: h (F_c/v_s + b)/m = 2.73 > 2.5 (RK4 step h = 0.002049 s, joint inertia m = "
         "30); smoothing_speed >= 0.0011, or more substeps"),
    ],
)  # fmt: skip
def test_bad_plants_on_a_robot(tt3000, make, error, message) -> None:
    with pytest.raises(error, match=f"^{re.escape(message)}$"):
        make_setup(tt3000, make())


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: JointFriction(coulomb=[1.0, -2.0, 0.0]),
         "plant.friction.coulomb[1] must be >= 0, got -2.0"),
        (lambda: JointFriction(viscous=-1.0), "plant.friction.viscous must be >= 0, got -1.0"),
        (lambda: JointFriction(viscous={"joint2": -0.5}),
         "plant.friction.viscous['joint2'] must be >= 0, got -0.5"),
        (lambda: JointFriction(smoothing_speed=0.0),
         "plant.friction.smoothing_speed must be > 0, got 0.0"),
        (lambda: Payload("ball_tip", -0.5), "plant.inertia.payload.mass must be >= 0 kg, got -0.5"),
        (lambda: Payload("ball_tip", 1.0, inertia=[1.0, -1.0, 1.0]),
         "plant.inertia.payload.inertia must be positive semi-definite, its smallest eigenvalue "
         "is -1"),
        (lambda: LinkDifference("link3", mass_scale=-1.0),
         "plant.inertia.links['link3'].mass_scale must be >= 0, got -1.0"),
        (lambda: LinkDifference("link3", com_offset=[0.0, 0.1]),
         "plant.inertia.links['link3'].com_offset must have shape (3,), got (2,)"),
        (lambda: InertialDifferences((LinkDifference("link3"), LinkDifference("link3"))),
         "plant.inertia.links names link 'link3' more than once"),
        (lambda: Actuators(delay=1.5),
         "plant.actuators.delay must be a whole number of samples >= 0, got 1.5"),
        (lambda: Actuators(delay=-1),
         "plant.actuators.delay must be a whole number of samples >= 0, got -1"),
        (lambda: Actuators(delay="2"),
         "plant.actuators.delay must be a whole number of samples >= 0, got '2'"),
        (lambda: Actuators(delay=True),
         "plant.actuators.delay must be a whole number of samples >= 0, got True"),
        (lambda: Actuators([10.0, 0.0, 5.0]),
         "plant.actuators.effort_limit[1] must be > 0, got 0.0"),
        (lambda: Actuators("datasheet"),
         "plant.actuators.effort_limit must be 'urdf', None or per-joint limits, got 'datasheet'"),
        (lambda: Plant(friction=Actuators()),
         "plant.friction must be a JointFriction, got Actuators(effort_limit='urdf', delay=0)"),
    ],
)  # fmt: skip
def test_bad_plant_parts(make, message) -> None:
    with pytest.raises(InputError, match=f"^{re.escape(message)}$"):
        make()


def test_a_link_whose_inertia_turns_negative(tt3000) -> None:
    plant = Plant(InertialDifferences((LinkDifference("link3", inertia_offset=[0, 0, -0.1]),)))
    message = (
        "plant.inertia.links['link3']: the plant's rotational inertia [[0.0, 0.0, 0.0], [0.0, "
        "0.0, 0.0], [0.0, 0.0, -0.1]] is not positive semi-definite (smallest eigenvalue -0.1 kg "
        "m²)"
    )
    with pytest.raises(InputError, match=f"^{re.escape(message)}$"):
        make_setup(tt3000, plant)
    assert Actuators(delay=2.0).delay == 2  # a whole number given as a float


def test_a_delay_is_whole_samples_whatever_the_rate(tt3000) -> None:
    setup = make_setup(tt3000, Plant(actuators=Actuators(None, delay=3)))
    assert setup.describe()["plant"]["actuators"]["delay_s"] == pytest.approx(3 / 244.0)


def test_bad_surfaces() -> None:
    for kwargs, message in (
        ({"friction": -0.1}, "friction must be >= 0, got -0.1"),
        ({"exponent": 0.5}, "exponent must be >= 1, got 0.5"),
        ({"friction_speed": 0.0}, "friction_speed must be > 0 m/s or rad/s, got 0.0"),
        ({"hunt_crossley": 1}, "hunt_crossley must be True or False, got 1"),
        ({"friction_axes": (0, 3)}, "friction_axes entries must be in 0..2, got 3"),
        ({"friction_axes": (1, 2)},
         "friction_axes must contain every axis the normal has a component on (axes [0]), got "
         "[1, 2]"),
        ({"friction_axes": (0, 0)}, "friction_axes must not repeat an axis, got [0, 0]"),
        ({"friction_axes": 0}, "friction_axes must be a sequence of axis indices, got 0"),
    ):  # fmt: skip
        with pytest.raises(InputError, match=f"^{re.escape(message)}$"):
            CompliantSurface([1.0, 0.0, 0.0], -0.01, 3000.0, **kwargs)


def test_surface_friction_needs_a_tangent_in_one_unit(tt3000) -> None:
    """On the TT3000's joint-space plane along the prismatic joint 1 the tangent directions
    are the revolute joints 2 and 3: μ F_n [N] cannot act along them (docs/plant.md)."""
    surface = CompliantSurface([1.0, 0.0, 0.0], -0.01, 3000.0, friction=0.2)
    message = (
        "environment.friction_axes: tangential friction μ F_n needs the surface's tangent in the "
        "unit of its normal, but the axes joint1 [m], joint2 [rad], joint3 [rad] mix units; give "
        "friction_axes with the axes of one unit (docs/plant.md: what tangential means in joint "
        "space)"
    )
    with pytest.raises(InputError, match=f"^{re.escape(message)}$"):
        make_setup(tt3000, environment=surface)
    # across the two revolute joints the tangent is in rad: a friction torque μ times the
    # normal torque is well defined
    revolute = CompliantSurface([0.0, 0.6, 0.8], 3.0, 300.0, friction=0.2, friction_axes=(1, 2))
    setup = make_setup(tt3000, environment=revolute)
    assert "surface_friction" in setup.describe()["plant"]["differences"]
    # only the normal's own axis: no tangent, the friction does nothing
    alone = replace(surface, friction_axes=(0,))
    np.testing.assert_array_equal(alone.tangent, np.zeros((3, 3)))
    make_setup(tt3000, environment=alone)


def test_a_history_keeps_the_applied_torque_and_saturation(tt3000, tmp_path) -> None:
    """Saved and loaded with the trial; a history saved before these arrays existed loads
    with applied = u and no saturation."""
    from ilic.io.history import History
    from ilic.io.npz import load_npz_with_info, save_npz_atomically
    from ilic.sim.trial import run_trial

    plant = Plant(actuators=Actuators([330.0, 5.0, 5.0], delay=1))
    setup = make_setup(tt3000, plant)
    feedforward = np.zeros((600, 3))
    feedforward[100:200, 1] = 20.0
    history = new_history(setup, ilic.LearningLaw(np.eye(3)))
    history.append(run_trial(setup, feedforward))
    path = history.save(tmp_path / "history.npz")
    loaded = History.load(path)
    np.testing.assert_array_equal(loaded[0].applied, history[0].applied)
    np.testing.assert_array_equal(loaded[0].saturated, history[0].saturated)
    assert loaded[0].saturated.dtype == bool and loaded[0].saturated[:, 1].sum() > 0
    assert loaded.metadata["plant"]["differences"] == ["saturation", "delay"]
    # an older file: no trials/applied, no trials/saturated
    contents, info = load_npz_with_info(path, "metadata.json", "history file", "ilic history")
    older = {k: v for k, v in contents.items() if k not in ("trials/applied", "trials/saturated")}
    older["metadata.json"] = np.frombuffer(json.dumps(info).encode(), dtype=np.uint8)
    save_npz_atomically(tmp_path / "older.npz", older)
    old = History.load(tmp_path / "older.npz")
    np.testing.assert_array_equal(old[0].applied, old[0].u)
    assert not old[0].saturated.any()
