"""Named plants for the bundled experiments: ``ideal`` (the model itself, exact sensing: the
noise-free limit) and ``realistic`` (an arm that is not its model, sensed like a real one).

The numbers are assumptions plausible for each arm, written down with their reasons in
docs/plant.md (which also gives the measured effect of each part):

- TT3000 (:func:`ilic.experiments.tt3000_paper`; robots/tt3000/ASSUMPTIONS.md): link masses
  off by 5–10 %, centres of mass by 1–2 cm, the rotational inertia the URDF's point masses
  lack, 0.3 kg of cabling at the ball; a ball-screw z axis (40 N Coulomb, 150 N s/m) and
  harmonic-drive joints (6 and 3 N m, 2 % of their effort limits); saturation at the URDF's
  effort limits, one sample (4.1 ms) of control delay; a Hunt–Crossley plane; the rig's
  encoders, force noise and off-line FFT differentiation
  (:func:`ilic.experiments.robustness.rig_sensing`).
- Panda (:func:`ilic.experiments.panda_table`): link masses off by ±5 %, two centres of mass
  by 5 mm, a 1 kg payload in the hand; the joint friction identified by Gaz et al. (2019);
  saturation at the URDF's effort limits, one sample (2 ms) of control delay; a table with
  Hunt–Crossley contact and Coulomb friction μ = 0.2; 19-bit joint encoders and a wrist
  force sensor with 0.3 N of noise.

The learner never sees any of this: laws and gain checks are built on ``setup.robot`` and
read the trial's log.

:class:`PlantChanges` varies a scenario (the ``[plant]`` table's keys beside ``scenario``,
docs/experiment_files.md): the payload's mass, a scale of every link's mass and of the joint
friction, the control delay, the Hunt–Crossley α of the contact, the bounds of Section 4
(Theorem 2) and the seed of the sensors' noise and of those perturbations, so that a sweep
can ask how much model error a gain tolerates.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ilic import _validation as check
from ilic.environments.compliant_surface import CompliantSurface
from ilic.errors import InputError
from ilic.experiments.experiment import Experiment
from ilic.experiments.robustness import rig_measurement, rig_sensing
from ilic.laws.measurement import Measurement
from ilic.robot import RobotModel
from ilic.sim.engine import MujocoEngine, engine_spec
from ilic.sim.perturbations import Perturbations
from ilic.sim.plant import (
    Actuators,
    InertialDifferences,
    JointFriction,
    LinkDifference,
    Payload,
    Plant,
)
from ilic.sim.sensing import EncoderQuantizer, ForceSensorNoise, Sensing

SCENARIOS = ("ideal", "realistic")

# -- TT3000 ------------------------------------------------------------------------------

#: Link differences: masses 5–10 % off, centres of mass 1–2 cm off along the links, and the
#: rotational inertia about z that the URDF's point masses do not have [kg m²].
TT3000_LINKS = (
    LinkDifference("carriage", mass_scale=1.05),
    LinkDifference("link2", 0.95, com_offset=[-0.02, 0.0, 0.0], inertia_offset=[0, 0, 0.05]),
    LinkDifference("link3", 1.10, com_offset=[0.01, 0.0, 0.0], inertia_offset=[0, 0, 0.02]),
)
TT3000_PAYLOAD = Payload("ball_tip", 0.3)  # [kg] cabling and connector at the ball
#: Joint 1 a ball-screw z axis [N, N s/m]; joints 2, 3 harmonic drives [N m, N m s/rad].
TT3000_COULOMB = (40.0, 6.0, 3.0)
TT3000_VISCOUS = (150.0, 2.0, 1.0)
TT3000_SMOOTHING = (0.005, 0.01, 0.02)  # v_s [m/s, rad/s, rad/s]
#: Hunt–Crossley damping c = 1.5 α k with α = 0.2 s/m (Marhefka & Orin) [N s/m²].
HUNT_CROSSLEY_ALPHA = 0.2  # [s/m]

# -- Panda -------------------------------------------------------------------------------

PANDA_LINKS = tuple(
    LinkDifference(f"panda_link{j}", mass_scale=scale, com_offset=offset)
    for j, scale, offset in (
        (1, 1.05, [0.0, 0.0, 0.0]),
        (2, 0.95, [0.0, 0.0, 0.0]),
        (3, 1.05, [0.0, 0.0, 0.0]),
        (4, 0.95, [0.005, 0.0, 0.0]),
        (5, 1.05, [0.0, 0.0, 0.0]),
        (6, 0.95, [0.0, 0.005, 0.0]),
        (7, 1.05, [0.0, 0.0, 0.0]),
    )
)
#: 1 kg held 10 cm out of the hand (near the TCP), a 6 cm cube's inertia [kg, m, kg m²].
PANDA_PAYLOAD = Payload("panda_hand", 1.0, [0.0, 0.0, 0.1], [6e-4, 6e-4, 6e-4])
#: Gaz et al. 2019 (IEEE RA-L 4(4):4147), τ_f = φ1/(1 + e^(−φ2 (q̇ + φ3))) − const: with
#: φ3 ≈ 0 this is (φ1/2) tanh(φ2 q̇ / 2), so F_c = φ1/2 [N m] and v_s = 2/φ2 [rad/s].
PANDA_PHI1 = (0.54615, 0.87224, 0.64068, 1.2794, 0.83904, 0.30301, 0.56489)
PANDA_PHI2 = (5.1181, 9.0657, 10.136, 5.5903, 8.3469, 17.133, 10.336)
TABLE_FRICTION = 0.2  # μ
TABLE_FRICTION_SPEED = 0.005  # v_s [m/s]
PANDA_ENCODER_BITS = 19  # counts per joint revolution 2^19 (1.2e-5 rad)
PANDA_FORCE_NOISE = 0.3  # [N] standard deviation per axis
PANDA_DERIVATIVE_CUTOFF_HZ = 20.0  # off-line FFT differentiation
PANDA_CONTACT_THRESHOLD = 2.0  # [N]: |F̂| above it is contact (about 7 noise deviations)
PANDA_VELOCITY_CUTOFF_HZ = 100.0  # the PD loop's on-line velocity filter


@dataclass(frozen=True)
class Scenario:
    """A named plant for one robot: the plant, the contact's true properties (fields of the
    experiment's :class:`CompliantSurface` to replace), the sensors, how the learner
    estimates a trial from their log, and what they are.

    The law of an experiment on this scenario leads its update by the plant's control delay
    (:func:`ilic.laws.base.apply_lead`): the delay of a rig is measured once, so the learner
    is told it; nothing else of the plant reaches the learner."""

    name: str
    robot: str
    plant: Plant | None
    contact: dict[str, float]
    sensing: Sensing | None
    measurement: Measurement | None
    notes: str
    perturbations: Perturbations | None = None  # Section 4's bounded perturbations

    def apply(self, experiment: Experiment) -> Experiment:
        """The experiment on this scenario's plant (its law and gains unchanged: they are the
        model's)."""
        setup = experiment.setup
        if setup.robot.name != self.robot:
            raise InputError(
                f"scenario {self.name!r} is for robot {self.robot!r}, the experiment's robot is "
                f"{setup.robot.name!r}"
            )
        environment = setup.environment
        contact = dict(self.contact)
        on_mujoco = self.plant is not None and isinstance(self.plant.engine, MujocoEngine)
        if on_mujoco:  # MuJoCo's contact is its own linear soft contact: no Hunt–Crossley law
            contact = {k: v for k, v in contact.items() if k not in ("hunt_crossley", "alpha")}
        if contact:
            if not isinstance(environment, CompliantSurface):
                raise InputError(
                    f"scenario {self.name!r} changes a compliant surface, the experiment's "
                    f"environment is {type(environment).__name__}"
                )
            if contact.get("hunt_crossley"):  # c = 1.5 α k on the experiment's own surface
                alpha = contact.pop("alpha", HUNT_CROSSLEY_ALPHA)
                contact["damping"] = 1.5 * alpha * environment.stiffness
            environment = replace(environment, **contact)
        setup = replace(setup, plant=self.plant, environment=environment, sensing=self.sensing)
        if self.perturbations is not None:
            setup = replace(setup, perturbations=self.perturbations)
        law = experiment.law
        actuators = None if self.plant is None else self.plant.actuators
        delay = 0 if actuators is None else actuators.delay
        if hasattr(law, "delay_samples"):
            law = replace(law, delay_samples=delay)  # type: ignore[type-var]
        notes = f"{experiment.notes} Scenario {self.name!r}: {self.notes}"
        return replace(experiment, setup=setup, law=law, notes=notes, measurement=self.measurement)

    def describe(self) -> dict[str, Any]:
        return {"name": self.name, "robot": self.robot, "notes": self.notes}


def scenario(name: str, robot: str) -> Scenario:
    """The scenario ``name`` (``"ideal"`` or ``"realistic"``) for ``robot`` (``"tt3000"``,
    ``"panda"``)."""
    if name not in SCENARIOS:
        raise InputError(f"unknown scenario {name!r}; scenarios: {', '.join(SCENARIOS)}")
    if name == "ideal":
        return Scenario("ideal", robot, None, {}, None, None, "the model itself, exact sensing")
    if robot not in REALISTIC:
        raise InputError(
            f"no realistic scenario for robot {robot!r}; realistic scenarios: "
            f"{', '.join(REALISTIC)}"
        )
    return REALISTIC[robot]()


def with_scenario(experiment: Experiment, name: str) -> Experiment:
    """``experiment`` on the scenario ``name`` for its robot, on the engine it ran on (its
    experiment file's content, if it has one, says so: a history of it rebuilds on the same
    plant)."""
    plant = experiment.setup.plant
    engine = "ilic" if plant is None else plant.engine
    changed = scenario(name, experiment.setup.robot.name).apply(experiment)
    if engine != "ilic":  # the scenario on the engine the experiment ran on
        changed = with_engine(changed, engine)
    return _with_spec_plant(changed, {"scenario": name}, replace_table=True)


def with_engine(experiment: Experiment, engine: str | MujocoEngine) -> Experiment:
    """``experiment`` with its plant on ``engine`` (``"ilic"``, ``"mujoco"`` or a
    :class:`~ilic.sim.engine.MujocoEngine`), its differences unchanged. On MuJoCo a
    Hunt–Crossley surface becomes MuJoCo's own linear contact, as a scenario's does
    (:meth:`Scenario.apply`): the experiment's surface without the Hunt–Crossley law."""
    spec = engine_spec(engine)
    setup = experiment.setup
    plant = setup.plant if setup.plant is not None else Plant(label="ideal")
    environment = setup.environment
    if (
        isinstance(spec, MujocoEngine)
        and isinstance(environment, CompliantSurface)
        and (environment.hunt_crossley)
    ):
        environment = replace(environment, hunt_crossley=False, damping=0.0)
    setup = replace(setup, plant=replace(plant, engine=spec), environment=environment)
    where = "MuJoCo" if isinstance(spec, MujocoEngine) else "ilic's engine"
    changed = replace(experiment, setup=setup, notes=f"{experiment.notes} On {where}.")
    name = "ilic" if spec == "ilic" else "mujoco"
    return _with_spec_plant(changed, {"engine": name}, replace_table=False)


def _with_spec_plant(
    experiment: Experiment, values: dict[str, Any], replace_table: bool
) -> Experiment:
    """The experiment with its file content's ``[plant]`` table updated (replaced, or given
    ``values`` beside its keys; an absent table starts as the ideal scenario)."""
    if experiment.spec is None:
        return experiment
    import copy

    spec = copy.deepcopy(experiment.spec)
    table = {} if replace_table else dict(spec.get("plant", {"scenario": "ideal"}))
    engine = spec.get("plant", {}).get("engine")
    if replace_table and engine is not None:
        table["engine"] = engine
    table.update(values)
    spec["plant"] = table
    return replace(experiment, spec=spec)


def tt3000_realistic() -> Scenario:
    """The TT3000's realistic scenario (module docstring, docs/plant.md)."""
    plant = Plant(
        InertialDifferences(TT3000_LINKS, TT3000_PAYLOAD),
        JointFriction(TT3000_COULOMB, TT3000_VISCOUS, TT3000_SMOOTHING),
        Actuators("urdf", delay=1),
        label="realistic",
    )
    contact = {"hunt_crossley": True}  # damping 1.5 α k, from the plane's stiffness
    notes = (
        "link masses 5-10 % off, centres of mass 1-2 cm off, link inertia the URDF lacks, "
        "0.3 kg at the ball; Coulomb friction 40 N, 6 N m, 3 N m and viscous 150 N s/m, "
        "2 and 1 N m s/rad; saturation at the URDF's effort limits; 1 sample of delay; a "
        "Hunt-Crossley plane (alpha = 0.2 s/m); the rig's encoders, force noise and FFT "
        "differentiation"
    )
    return Scenario("realistic", "tt3000", plant, contact, rig_sensing(), rig_measurement(), notes)


def panda_sensing() -> Sensing:
    """The Panda's realistic sensors (module constants): 19-bit joint encoders in the PD
    loop and in the log, a wrist force sensor with Gaussian noise."""
    counts = 2**PANDA_ENCODER_BITS
    return Sensing(
        EncoderQuantizer(np.full(7, 2 * np.pi / counts)),
        ForceSensorNoise(np.full(3, PANDA_FORCE_NOISE), np.zeros(3)),
        velocity_cutoff_hz=PANDA_VELOCITY_CUTOFF_HZ,
    )


def panda_measurement() -> Measurement:
    """How the learner reads the Panda's logs: FFT differentiation at
    :data:`PANDA_DERIVATIVE_CUTOFF_HZ` with the force through the same low-pass (so that the
    sensor's broadband noise does not enter ŵ unfiltered), contact where
    |F̂| > :data:`PANDA_CONTACT_THRESHOLD` (several standard deviations of the noise)."""
    return Measurement(
        PANDA_DERIVATIVE_CUTOFF_HZ, "fft", PANDA_CONTACT_THRESHOLD, filter_force=True
    )


def panda_realistic() -> Scenario:
    """The Panda table task's realistic scenario (module docstring, docs/plant.md)."""
    plant = Plant(
        InertialDifferences(PANDA_LINKS, PANDA_PAYLOAD),
        JointFriction(
            coulomb=[phi / 2 for phi in PANDA_PHI1],
            smoothing_speed=[2 / phi for phi in PANDA_PHI2],
        ),
        Actuators("urdf", delay=1),
        label="realistic",
    )
    contact = {
        "hunt_crossley": True,
        "friction": TABLE_FRICTION,
        "friction_speed": TABLE_FRICTION_SPEED,
    }
    notes = (
        "link masses 5 % off, two centres of mass 5 mm off, a 1 kg payload in the hand; the "
        "joint friction of Gaz et al. (2019); saturation at the URDF's effort limits; 1 sample "
        "of delay; a Hunt-Crossley table (alpha = 0.2 s/m) with Coulomb friction mu = 0.2; "
        "19-bit encoders, 0.3 N of force noise, FFT differentiation"
    )
    return Scenario(
        "realistic", "panda", plant, contact, panda_sensing(), panda_measurement(), notes
    )


#: The realistic scenario of each robot that has one.
REALISTIC: dict[str, Callable[[], Scenario]] = {
    "tt3000": tt3000_realistic,
    "panda": panda_realistic,
}


# -- varying a scenario --------------------------------------------------------------------

#: The ``[plant]`` keys that set the MuJoCo plant's options (:class:`PlantChanges`).
MUJOCO_KEYS = ("contact_frame", "contact_geometry", "contact_radius", "integrator",
               "mujoco_substeps", "mujoco_impedance")  # fmt: skip


@dataclass(frozen=True)
class PlantChanges:
    """Changes to a named scenario: the keys of an experiment file's ``[plant]`` table beside
    ``scenario`` (docs/experiment_files.md). None (or 0 for a bound) leaves the scenario's own.

    - ``payload`` [kg]: the mass of the payload the model lacks, at ``payload_frame``
      (default: the scenario's payload frame, the TT3000's ball, the Panda's hand);
    - ``mass_scale`` [-]: every moving link's mass times this, on top of the scenario's
      link errors (the centres of mass and rotational inertias stay);
    - ``friction_scale`` [-]: the scenario's joint friction (Coulomb and viscous) times this;
    - ``delay`` [samples]: the control delay (the law's lead follows it, as for the scenario);
    - ``hunt_crossley_alpha`` [s/m]: α of the scenario's Hunt–Crossley contact, c = 1.5 α k;
    - ``initial_state_bound``, ``dynamics_bound``, ``noise_bound``: b_q0 [rad | m, rad/s |
      m/s], b_d [N m | N], b_n [units of w] of Theorem 2 (Section 4, eqs. 45–47;
      :class:`ilic.sim.perturbations.Perturbations`);
    - ``seed``: the seed of the sensors' noise and of those perturbations;
    - ``engine``: what integrates the plant, ``"ilic"`` or ``"mujoco"`` (:mod:`ilic.sim.engine`),
      with MuJoCo's ``contact_frame``, ``contact_geometry`` (``"sphere"`` or ``"link"``),
      ``contact_radius`` [m], ``integrator``, ``mujoco_substeps`` and ``mujoco_impedance``
      (:class:`~ilic.sim.engine.MujocoEngine`); on MuJoCo the scenario's Hunt–Crossley contact
      does not apply (MuJoCo's contact is its own);
    - ``surface_friction`` μ [-]: the surface's Coulomb friction (on MuJoCo the contact
      pair's, along the world's tangent plane; on ilic's engine the surface's, along its
      tangent in task coordinates).
    """

    payload: float | None = None  # [kg]
    payload_frame: str | None = None
    mass_scale: float | None = None  # [-]
    friction_scale: float | None = None  # [-]
    delay: int | None = None  # [samples]
    hunt_crossley_alpha: float | None = None  # [s/m]
    initial_state_bound: float = 0.0  # b_q0
    dynamics_bound: float = 0.0  # b_d
    noise_bound: float = 0.0  # b_n
    seed: int | None = None
    engine: str | None = None  # "ilic" | "mujoco"
    contact_frame: str | None = None
    contact_geometry: str | None = None  # "sphere" | "link"
    contact_radius: float | None = None  # [m]
    integrator: str | None = None
    mujoco_substeps: int | None = None
    mujoco_impedance: float | None = None
    surface_friction: float | None = None  # μ

    def __post_init__(self) -> None:
        for name, unit in (("payload", "kg"), ("mass_scale", ""), ("friction_scale", ""),
                           ("hunt_crossley_alpha", "s/m")):  # fmt: skip
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, check.non_negative(value, f"plant.{name}", unit))
        for name in ("initial_state_bound", "dynamics_bound", "noise_bound"):
            object.__setattr__(self, name, check.non_negative(getattr(self, name), f"plant.{name}"))
        for name in ("delay", "seed"):
            value = getattr(self, name)
            if value is not None and (isinstance(value, bool) or not isinstance(value, int)
                                      or value < 0):  # fmt: skip
                raise InputError(f"plant.{name} must be an integer >= 0, got {value!r}")
        if self.payload_frame is not None and not isinstance(self.payload_frame, str):
            frame = self.payload_frame
            raise InputError(f"plant.payload_frame must be a frame name, got {frame!r}")
        if self.surface_friction is not None:
            friction = check.non_negative(self.surface_friction, "plant.surface_friction")
            object.__setattr__(self, "surface_friction", friction)
        mujoco = {
            name: getattr(self, name) for name in MUJOCO_KEYS if getattr(self, name) is not None
        }
        engine = self.engine
        if engine == "mujoco" and self.hunt_crossley_alpha is not None:
            raise InputError(
                "plant.hunt_crossley_alpha sets ilic's Hunt-Crossley contact, which the MuJoCo "
                "plant does not use (MuJoCo's contact is its own linear spring-damper)"
            )
        if mujoco and engine != "mujoco":
            raise InputError(
                f"plant.{next(iter(mujoco))} is an option of the MuJoCo plant: set plant.engine "
                "= 'mujoco'"
            )
        if engine is not None:
            engine_spec(engine)  # a known name

    def engine_spec(self) -> str | MujocoEngine | None:
        """The plant's engine: None (the scenario's own), ``"ilic"`` or a MujocoEngine."""
        if self.engine is None:
            return None
        if self.engine == "ilic":
            return "ilic"
        options = {
            "contact_frame": self.contact_frame, "contact_geometry": self.contact_geometry,
            "contact_radius": self.contact_radius, "integrator": self.integrator,
            "substeps": self.mujoco_substeps, "impedance": self.mujoco_impedance,
        }  # fmt: skip
        return MujocoEngine(**{k: v for k, v in options.items() if v is not None})

    @property
    def bounds(self) -> tuple[float, float, float]:
        return self.initial_state_bound, self.dynamics_bound, self.noise_bound

    def apply(self, base: Scenario, robot: RobotModel) -> Scenario:
        """``base`` with these changes, for ``robot`` (whose links ``mass_scale`` scales)."""
        plant = base.plant
        inertia = None if plant is None else plant.inertia
        friction = None if plant is None else plant.friction
        actuators = None if plant is None else plant.actuators
        changed: list[str] = []
        if self.payload is not None or self.payload_frame is not None:
            inertia = self._with_payload(base, inertia)
            changed.append(f"payload {inertia.payload.mass:g} kg at {inertia.payload.frame}")
        if self.mass_scale is not None:
            inertia = _scaled_links(inertia, robot, self.mass_scale)
            changed.append(f"link masses x {self.mass_scale:g}")
        if self.friction_scale is not None:
            if friction is None:
                raise InputError(
                    f"plant.friction_scale scales the scenario's joint friction, and scenario "
                    f"{base.name!r} of robot {base.robot!r} has none"
                )
            friction = replace(
                friction,
                coulomb=_scaled(friction.coulomb, self.friction_scale),
                viscous=_scaled(friction.viscous, self.friction_scale),
            )
            changed.append(f"joint friction x {self.friction_scale:g}")
        if self.delay is not None:
            actuators = replace(actuators or Actuators(None), delay=self.delay)
            changed.append(f"{self.delay} samples of delay")
        new_plant = plant
        engine = self.engine_spec()
        if changed:  # the plant's own parts changed
            label = base.name if plant is None else plant.label
            current = "ilic" if plant is None else plant.engine
            new_plant = Plant(inertia, friction, actuators, label=f"{label}, varied",
                              engine=current)  # fmt: skip
        if engine is not None:
            new_plant = replace(new_plant or Plant(label=base.name), engine=engine)
            changed.append("on MuJoCo" if isinstance(engine, MujocoEngine) else "on ilic's engine")
        contact = dict(base.contact)
        if self.surface_friction is not None:
            contact["friction"] = self.surface_friction
            changed.append(f"surface friction mu = {self.surface_friction:g}")
        if self.hunt_crossley_alpha is not None:
            if not contact.get("hunt_crossley"):
                raise InputError(
                    f"plant.hunt_crossley_alpha sets the scenario's Hunt-Crossley contact, and "
                    f"scenario {base.name!r} has none"
                )
            contact["alpha"] = self.hunt_crossley_alpha
            changed.append(f"Hunt-Crossley alpha {self.hunt_crossley_alpha:g} s/m")
        sensing = base.sensing
        perturbations = base.perturbations
        if any(self.bounds):
            perturbations = Perturbations(*self.bounds, seed=self.seed or 0)
            changed.append(
                "Section 4 bounds b_q0 = {:g}, b_d = {:g}, b_n = {:g}".format(*self.bounds)
            )
        if self.seed is not None:
            if sensing is not None:
                sensing = replace(sensing, seed=self.seed)
            if perturbations is not None:
                perturbations = replace(perturbations, seed=self.seed)
            changed.append(f"seed {self.seed}")
        notes = base.notes + ("; changed: " + ", ".join(changed) if changed else "")
        return replace(base, plant=new_plant, contact=contact, sensing=sensing,
                       perturbations=perturbations, notes=notes)  # fmt: skip

    def _with_payload(
        self, base: Scenario, inertia: InertialDifferences | None
    ) -> InertialDifferences:
        current = None if inertia is None else inertia.payload
        frame = self.payload_frame or (None if current is None else current.frame)
        if frame is None:
            raise InputError(
                f"plant.payload needs plant.payload_frame: scenario {base.name!r} has no payload"
            )
        mass = self.payload if self.payload is not None else (
            0.0 if current is None else current.mass)  # fmt: skip
        if current is not None and current.frame == frame:
            payload = replace(current, mass=mass)
        else:
            payload = Payload(frame, mass)
        links = () if inertia is None else inertia.links
        return InertialDifferences(links, payload)


def _scaled(value: Any, scale: float) -> Any:
    """A per-joint value (number, vector or {joint: value}) times ``scale``; None stays."""
    if value is None:
        return None
    if isinstance(value, dict):
        return {joint: number * scale for joint, number in value.items()}
    return np.asarray(value, dtype=float) * scale


def _scaled_links(
    inertia: InertialDifferences | None, robot: RobotModel, scale: float
) -> InertialDifferences:
    """Every moving link of ``robot`` with its mass times ``scale`` on top of ``inertia``'s."""
    own = {} if inertia is None else {entry.link: entry for entry in inertia.links}
    links = tuple(
        replace(own[link], mass_scale=own[link].mass_scale * scale)
        if link in own
        else LinkDifference(link, mass_scale=scale)
        for link in robot.link_names
    )
    links += tuple(entry for link, entry in own.items() if link not in robot.link_names)
    return InertialDifferences(links, None if inertia is None else inertia.payload)


def varied_scenario(
    experiment: Experiment, name: str, changes: PlantChanges | None = None
) -> Experiment:
    """``experiment`` on the scenario ``name`` for its robot, varied by ``changes``."""
    base = scenario(name, experiment.setup.robot.name)
    if changes is not None:
        base = changes.apply(base, experiment.setup.robot)
    return base.apply(experiment)
