"""The plant on MuJoCo (docs/mujoco_plant.md) against independent truths: ilic's own loop on
the surface MuJoCo's probe measured (two engines, one trial), the closed forms of MuJoCo's
soft contact, Pinocchio's M(q) for the same plant, Coulomb's law for the surface friction,
the actuators' delay and saturation, the task force a wrist sensor reads; and MuJoCo's
refusals, each one line naming what is wrong."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import ilic
from ilic.errors import ExperimentFileError, InputError, MujocoError
from ilic.experiments.experiment_file import bundled_experiment, parse_experiment
from ilic.experiments.scenarios import with_engine, with_scenario
from ilic.experiments.source import load_source
from ilic.sim import Plant
from ilic.sim.engine import MujocoEngine

TT3000_URDF = Path(ilic.robot.bundled_urdf("tt3000"))


@pytest.fixture(scope="module")
def tt3000_experiment():
    return load_source("tt3000")


@pytest.fixture(scope="module")
def panda_experiment():
    return load_source("panda_table")


def on_mujoco(setup: ilic.Setup, **options) -> ilic.Setup:
    return replace(setup, plant=Plant(label="ideal", engine=MujocoEngine(**options)))


# -- two engines agree where they should ------------------------------------------------------


@pytest.mark.parametrize("name", ["tt3000", "panda"])
def test_mujoco_and_ilic_agree_on_the_ideal_plant(name, tt3000_experiment, panda_experiment):
    """The same trial on MuJoCo and on ilic's loop against the surface MuJoCo's probe
    measured: q within 1e-4 (m or rad) and the peak contact force within 2 %."""
    experiment = tt3000_experiment if name == "tt3000" else panda_experiment
    setup = on_mujoco(experiment.setup)
    surface = setup.realised_environment
    mujoco_record = ilic.run_trial(setup)
    ilic_record = ilic.run_trial(replace(experiment.setup, environment=surface))
    assert np.abs(mujoco_record.q - ilic_record.q).max() < 1e-4
    axis = int(np.flatnonzero(surface.normal)[0])
    peak_mujoco = np.abs(mujoco_record.force[:, axis]).max()
    peak_ilic = np.abs(ilic_record.force[:, axis]).max()
    assert peak_ilic > 10  # the trial presses
    assert abs(peak_mujoco / peak_ilic - 1) < 0.02
    assert mujoco_record.contact.sum() == pytest.approx(ilic_record.contact.sum(), rel=0.01)


def test_the_probe_measures_mujocos_closed_form(tt3000_experiment):
    """In MuJoCo's direct form with a constant impedance d the normal contact is
    k d + c ḋ + m_E d̈ with k = stiffness/((1 − d) Â), c = damping/((1 − d) Â) and m_E =
    d/((1 − d) Â): the probe finds the requested k and c, m_E from Â that MuJoCo reports, and
    the contact starting where the experiment's surface says."""
    import mujoco

    surface = replace(tt3000_experiment.setup.environment, damping=40.0)
    setup = on_mujoco(replace(tt3000_experiment.setup, environment=surface), impedance=0.05)
    arm = setup.mujoco_arm
    probe = arm.probe
    assert probe.stiffness == pytest.approx(3000.0, rel=1e-6)
    assert probe.damping == pytest.approx(40.0, rel=1e-6)
    assert probe.offset == pytest.approx(-0.02, abs=1e-9)
    assert probe.residual < 1e-6 and probe.spread < 1e-6
    data = mujoco.MjData(arm.model)
    data.qpos[arm.qpos] = [-0.025, 0.3, 0.2]
    mujoco.mj_forward(arm.model, data)
    inverse_inertia = data.efc_diagA[data.contact[0].efc_address]
    assert probe.mass == pytest.approx(0.05 / (0.95 * inverse_inertia), rel=1e-3)
    # the realised surface is the experiment's, measured
    realised = setup.realised_environment
    assert realised.stiffness == probe.stiffness and realised.mass == probe.mass
    assert np.array_equal(realised.normal, surface.normal)


def test_mujocos_mass_matrix_is_pinocchios_for_the_realistic_plant(tt3000_experiment):
    """The realistic TT3000 (link errors, a payload body, friction, armature) on MuJoCo: the
    build compares MuJoCo's M(q), g(q) with Pinocchio's plant and records the gap."""
    experiment = with_engine(with_scenario(tt3000_experiment, "realistic"), "mujoco")
    arm = experiment.setup.mujoco_arm
    assert arm.notes["inertia_agreement"] < 1e-6
    import mujoco

    payload = mujoco.mj_name2id(arm.model, mujoco.mjtObj.mjOBJ_BODY, "ilic_payload")
    assert arm.model.body_mass[payload] == pytest.approx(0.3)
    assert arm.model.dof_frictionloss[arm.dof].tolist() == [40.0, 6.0, 3.0]
    assert arm.model.dof_damping[arm.dof].tolist() == [150.0, 2.0, 1.0]
    assert arm.model.actuator_ctrlrange[arm.actuator].tolist() == [
        [-2000.0, 2000.0], [-300.0, 300.0], [-150.0, 150.0]]  # fmt: skip
    # a point mass given an inertia about z is raised to satisfy the triangle inequality
    balanced = {entry["body"] for entry in arm.notes["bounds"]["inertia"]}
    assert balanced == {"link2", "link3"}


def test_the_wrist_sensor_reads_the_contact_as_the_task_sees_it(panda) -> None:
    """For a force f at a point of the frame's body, Jᵀ F = J_pᵀ f: the task force that a
    sensor at the task frame reports gives the contact's joint torques (X = q, a pose); a
    translation task reads f itself."""
    rng = np.random.default_rng(3)
    q = pin.randomConfiguration(panda.model)
    frame = panda.frame_id("panda_hand")
    pin.framesForwardKinematics(panda.model, panda.data, q)
    origin = panda.data.oMf[frame].translation
    point, force = origin + rng.normal(size=3) * 0.05, rng.normal(size=3) * 10
    pin.computeJointJacobians(panda.model, panda.data, q)
    pin.updateFramePlacements(panda.model, panda.data)
    jacobian = pin.getFrameJacobian(panda.model, panda.data, frame, pin.LOCAL_WORLD_ALIGNED)
    at_point = jacobian[:3] - pin.skew(point - origin) @ jacobian[3:]  # J_p
    torques = at_point.T @ force
    joint = ilic.JointSpace(panda)
    assert np.allclose(joint.contact_force(q, frame, point, force), torques, atol=1e-10)
    pose = ilic.FramePose(panda, "panda_hand")
    task_force = pose.contact_force(q, frame, point, force)
    assert np.allclose(pose.jacobian(q).T @ task_force, torques, atol=1e-9)
    position = ilic.FramePosition(panda, "panda_hand")
    assert np.array_equal(position.contact_force(q, frame, point, force), force)


def test_surface_friction_is_coulombs_law_in_the_worlds_tangent_plane(tt3000_experiment):
    """The TT3000 on MuJoCo sliding on a plane with μ = 0.15: the tangential force that the
    joint torques of the record imply (J_tᵀ f_t = F₂,₃) is μ F_n, against the sliding."""
    experiment = with_engine(tt3000_experiment, "mujoco")
    surface = replace(experiment.setup.environment, friction=0.15)
    setup = replace(experiment.setup, environment=surface)
    record = ilic.run_trial(setup)
    robot = setup.robot
    frame = robot.frame_id("ball_tip")
    samples = np.flatnonzero(record.contact & (record.force[:, 0] > 2.0))[::150]
    assert len(samples) > 8
    for i in samples:
        pin.computeJointJacobians(robot.model, robot.data, record.q[i])
        pin.updateFramePlacements(robot.model, robot.data)
        jacobian = pin.getFrameJacobian(robot.model, robot.data, frame,
                                        pin.LOCAL_WORLD_ALIGNED)[:3]  # fmt: skip
        tangential = np.linalg.solve(jacobian[:2, 1:].T, record.force[i, 1:])
        sliding = (jacobian @ record.v[i])[:2]
        assert np.linalg.norm(tangential) == pytest.approx(0.15 * record.force[i, 0], rel=1e-3)
        assert tangential @ sliding < 0
    # sliding leaves the normal force the surface's spring: k d (MuJoCo's soft cone adds
    # normal force to a sliding contact; its friction regularisation keeps that small)
    in_contact = record.contact & (record.force[:, 0] > 2.0)
    depth = surface.offset - record.x[in_contact, 0]
    realised = setup.realised_environment
    spring = realised.stiffness * depth - realised.mass * record.xdd[in_contact, 0]
    assert np.abs(record.force[in_contact, 0] / spring - 1).max() < 5e-3
    # the realised surface keeps no friction on a joint-space task (its tangent mixes m, rad)
    assert realised.friction == 0.0


def test_the_drives_get_the_delayed_command_clamped_at_their_limits(tt3000_experiment):
    """Realistic TT3000 on MuJoCo: the joints receive u_{i−1} (u_0 first), clamped at the
    effort limits (MuJoCo's ctrlrange), and the record says where it saturated."""
    experiment = with_engine(with_scenario(tt3000_experiment, "realistic"), "mujoco")
    setup = experiment.setup
    feedforward = np.zeros((setup.settings.samples, 3))
    feedforward[1000:1010, 1] = 900.0  # beyond joint 2's 300 N m
    record = ilic.run_trial(setup, feedforward)
    delayed = np.vstack([record.u[:1], record.u[:-1]])
    limits = np.array([2000.0, 300.0, 150.0])
    assert np.allclose(record.applied, np.clip(delayed, -limits, limits), atol=1e-9)
    assert np.array_equal(record.saturated, np.abs(delayed) > limits)
    assert record.saturated[1001:1005, 1].all()


def test_the_learner_reads_mujocos_logs_as_any_other(tt3000_experiment, tmp_path):
    """Three trials learned on MuJoCo (the learner sees only the logs): ŵ falls, and the
    history keeps the build's probe."""
    experiment = with_engine(tt3000_experiment, "mujoco")
    history = experiment.learn(3, progress=False, path=tmp_path / "history")
    rms = [np.sqrt(np.mean(t.w_measured[:, 0] ** 2)) for t in history.trials]
    assert rms[2] < 0.4 * rms[0]
    plant = history.metadata["plant"]
    assert plant["engine"]["engine"] == "mujoco"
    assert plant["mujoco"]["probe"]["stiffness"] == pytest.approx(3000.0, rel=1e-6)


# -- experiment files, the command line -----------------------------------------------------------


def test_an_experiment_file_puts_its_plant_on_mujoco():
    text = bundled_experiment("tt3000").read_text() + (
        '\n[plant]\nscenario = "realistic"\nengine = "mujoco"\nsurface_friction = 0.15\n'
        'contact_radius = 0.012\n'
    )  # fmt: skip
    from ilic.experiments.experiment_file import build_experiment

    experiment = build_experiment(parse_experiment(text, "<mujoco>"))
    setup = experiment.setup
    assert setup.plant.engine == MujocoEngine(contact_radius=0.012)
    assert setup.environment.friction == 0.15 and not setup.environment.hunt_crossley
    assert setup.mujoco_arm.plane.height == pytest.approx(0.52)
    assert experiment.spec["plant"]["engine"] == "mujoco"


@pytest.mark.parametrize(
    "table, message",
    [
        ('contact_radius = 0.01', "plant.contact_radius is an option of the MuJoCo plant: set "
                                  "plant.engine = 'mujoco'"),
        ('engine = "mujoco"\ncontact_geometry = "mesh"', "plant.contact_geometry must be one of "
                                                         "'sphere', 'link'"),
        ('engine = "mujoco"\ncontact_radius = -1.0', "plant.contact_radius must be > 0"),
        ('engine = "mujoco"\ncontact_geometry = "link"', "link 'ball_tip' (of contact frame "
                                                         "'ball_tip') has no collision geometry"),
        ('engine = "mujoco"\ncontact_frame = "base"', "plant.contact_frame 'base' is fixed to "
                                                      "the world"),
        ('engine = "mujoco"\nscenario = "realistic"\nhunt_crossley_alpha = 0.3',
         "plant.hunt_crossley_alpha sets ilic's Hunt-Crossley contact, which the MuJoCo plant "
         "does not use"),
    ],
)  # fmt: skip
def test_bad_mujoco_options_name_the_key(table, message):
    text = bundled_experiment("tt3000").read_text() + f"\n[plant]\n{table}\n"
    from ilic.experiments.experiment_file import build_experiment

    with pytest.raises(ExperimentFileError, match=re.escape(message)):
        build_experiment(parse_experiment(text, "<bad>"))


def ball_with_collision(tmp_path: Path, geometry: str) -> Path:
    """The TT3000's URDF with a collision element on its ball."""
    text = TT3000_URDF.read_text().replace(
        '<link name="ball_tip">',
        f'<link name="ball_tip"><collision><geometry>{geometry}</geometry></collision>',
    )
    path = tmp_path / "tt3000_collision.urdf"
    path.write_text(text)
    return path


def experiment_on(urdf: Path, plant: str) -> str:
    text = bundled_experiment("tt3000").read_text().replace(
        '[robot]\nname = "tt3000"', f'[robot]\nurdf = "{urdf}"')
    return text.replace('reference]\nkind = "paper"', 'reference]\nkind = "paper"') + (
        f"\n[plant]\n{plant}\n")  # fmt: skip


def test_the_contact_links_own_geometry_touches_the_surface(tmp_path):
    """contact_geometry = 'link': the ball's collision sphere (radius 12 mm, from the URDF)
    touches a plane at the surface itself, so contact starts 12 mm higher, where the probe
    measures it; its stiffness is still the surface's."""
    urdf = ball_with_collision(tmp_path, '<sphere radius="0.012"/>')
    from ilic.experiments.experiment_file import build_experiment

    text = experiment_on(urdf, 'engine = "mujoco"\ncontact_geometry = "link"')
    setup = build_experiment(parse_experiment(text, "<link>")).setup
    probe = setup.mujoco_arm.probe
    assert probe.offset == pytest.approx(-0.02 + 0.012, abs=1e-9)
    assert probe.stiffness == pytest.approx(3000.0, rel=1e-6)


def test_a_collision_mesh_mujoco_cannot_read_is_converted_or_refused(tmp_path):
    """A DAE collision mesh is converted to STL for MuJoCo; a file that is no mesh is
    refused naming the link and what went wrong; a device, or a path outside the URDF's
    folder, is refused before it is opened."""
    from ilic.experiments.experiment_file import build_experiment

    panda_hand = Path(ilic.robot._example_robot_urdf("panda")[0]).parents[1]
    dae = tmp_path / "hand.dae"  # a mesh is read only inside the URDF's folder
    shutil.copy(panda_hand / "meshes" / "visual" / "hand.dae", dae)
    urdf = ball_with_collision(tmp_path, f'<mesh filename="{dae}" scale="0.1 0.1 0.1"/>')
    text = experiment_on(urdf, 'engine = "mujoco"\ncontact_geometry = "link"')
    setup = build_experiment(parse_experiment(text, "<dae>")).setup
    assert setup.mujoco_arm.probe.stiffness == pytest.approx(3000.0, rel=1e-3)
    broken = tmp_path / "broken.stl"
    broken.write_bytes(b"solid nothing\nthis is no mesh\n")
    urdf = ball_with_collision(tmp_path, f'<mesh filename="{broken}"/>')
    text = experiment_on(urdf, 'engine = "mujoco"\ncontact_geometry = "link"')
    with pytest.raises(ExperimentFileError, match=r"MuJoCo cannot (read|compile).*ball_tip"):
        build_experiment(parse_experiment(text, "<broken>"))
    garbage = tmp_path / "garbage.ply"
    garbage.write_bytes(b"\x00\x01 not a ply")
    urdf = ball_with_collision(tmp_path, f'<mesh filename="{garbage}"/>')
    text = experiment_on(urdf, 'engine = "mujoco"\ncontact_geometry = "link"')
    with pytest.raises(ExperimentFileError, match=r"link 'ball_tip': MuJoCo cannot read its "
                                                  r"collision mesh garbage.ply"):  # fmt: skip
        build_experiment(parse_experiment(text, "<garbage>"))
    for hostile in ("/dev/zero", "../../../../etc/shadow", str(panda_hand / "srdf")):
        urdf = ball_with_collision(tmp_path, f'<mesh filename="{hostile}"/>')
        text = experiment_on(urdf, 'engine = "mujoco"\ncontact_geometry = "link"')
        with pytest.raises(ExperimentFileError, match=r"ball_tip.*(outside|not a regular)"):
            build_experiment(parse_experiment(text, "<hostile>"))


@pytest.mark.parametrize(
    "surface, message",
    [
        (dict(hunt_crossley=True), "MuJoCo's contact is a linear spring-damper"),
        (dict(exponent=1.5), "MuJoCo's contact is a linear spring-damper"),
        (dict(mass=1.0), "a surface with inertia (mass > 0) moves with the tool"),
        (dict(normal=np.array([0.0, 1.0, 0.0]), offset=0.5),
         "a joint-space surface becomes a plane in MuJoCo's world only when its normal is one "
         "prismatic joint, got a normal on joint2 [rad]"),
    ],
)  # fmt: skip
def test_surfaces_mujoco_cannot_express_are_refused(tt3000_experiment, surface, message):
    environment = replace(tt3000_experiment.setup.environment, **surface)
    with pytest.raises(MujocoError, match=re.escape(message)):
        on_mujoco(replace(tt3000_experiment.setup, environment=environment))


def test_a_user_environment_runs_on_ilics_engine_only(tt3000_experiment):
    user = ilic.UserEnvironment(3, lambda x, xd, t: np.zeros(3))
    with pytest.raises(MujocoError, match="a UserEnvironment is a formula"):
        on_mujoco(replace(tt3000_experiment.setup, environment=user))


def test_an_unknown_engine_is_refused():
    with pytest.raises(InputError, match="plant.engine must be one of ilic, mujoco"):
        Plant(engine="bullet")


def test_the_command_line_runs_on_mujoco_and_refuses_in_one_line(tmp_path):
    run = subprocess.run(
        [sys.executable, "-m", "ilic.cli", "simulate", "tt3000", "--engine", "mujoco", "--log-out",
         str(tmp_path / "log.csv"), "--json"], capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    assert '"peak_force": 109.6' in run.stdout
    bad = tmp_path / "bad.toml"
    bad.write_text(bundled_experiment("tt3000").read_text()
                   + '\n[plant]\nengine = "mujoco"\ncontact_geometry = "link"\n')  # fmt: skip
    run = subprocess.run(
        [sys.executable, "-m", "ilic.cli", "simulate", str(bad), "--log-out",
         str(tmp_path / "log2.csv")], capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert run.returncode == 2
    assert len(run.stderr.strip().splitlines()) == 1
    assert "link 'ball_tip'" in run.stderr and "no collision geometry" in run.stderr
