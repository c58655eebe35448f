"""The learner's surface identification (ilic.laws.surface_identification) against surfaces
built by hand: a plane the arm slides on with Coulomb friction, the TT3000's joint-space plane
with friction torques on its revolute joints, and the cases it must refuse to fit."""

from __future__ import annotations

import re

import numpy as np
import pytest

import ilic
from ilic.errors import InputError
from ilic.laws.surface_identification import SurfaceEstimate, SurfaceIdentification


def sliding_on_a_plane(normal, stiffness=1e4, friction=0.3, samples=400, noise=0.0, seed=0):
    """A tool sliding 15 cm across the plane n·X = 0, pressed 1–3 mm in, with Coulomb friction
    μ F_n against the sliding: (X, Ẋ, F, contact)."""
    normal = np.asarray(normal, dtype=float) / np.linalg.norm(normal)
    tangent = np.cross(normal, [1.0, 0.0, 0.0])
    tangent /= np.linalg.norm(tangent)
    other = np.cross(normal, tangent)
    t = np.linspace(0.0, 1.0, samples)
    depth = 1e-3 * (2.0 + np.sin(6 * np.pi * t))
    along = 0.15 * t - 0.01 * np.sin(2 * np.pi * t)
    x = along[:, None] * tangent + 0.01 * t[:, None] * other - depth[:, None] * normal
    xd = np.gradient(x, t, axis=0)
    sliding = xd - np.outer(xd @ normal, normal)
    speed = np.linalg.norm(sliding, axis=1, keepdims=True)
    push = stiffness * depth
    force = push[:, None] * normal - friction * push[:, None] * sliding / np.maximum(speed, 1e-9)
    force += np.random.default_rng(seed).normal(0.0, noise, force.shape)
    return x, xd, force, np.ones(samples, bool)


@pytest.fixture(scope="module")
def position_task(panda):
    return ilic.FramePosition(panda, "panda_hand")


@pytest.mark.parametrize("normal", [[0.0, 0.0, 1.0], [0.0, 0.6, 0.8], [0.3, -0.2, 0.93]])
def test_a_plane_slid_on_with_friction(position_task, normal):
    """k to 1 %, the normal to 0.5° and μ to 5 %, where the force's own direction is tilted
    by atan μ = 17° from the normal."""
    x, xd, force, contact = sliding_on_a_plane(normal, noise=0.3)
    estimate = SurfaceIdentification().identify(position_task, x, xd, force, contact)
    assert estimate.source == "identified" and estimate.samples == 400
    assert estimate.stiffness == pytest.approx(1e4, rel=0.01)
    unit = np.asarray(normal) / np.linalg.norm(normal)
    assert np.degrees(np.arccos(estimate.normal @ unit)) < 0.5
    assert estimate.friction == pytest.approx(0.3, rel=0.05)
    assert estimate.residual < 0.05 and estimate.offset == pytest.approx(0.0, abs=1e-3)
    principal = np.linalg.svd(force, full_matrices=False)[2][0]
    assert np.degrees(np.arccos(abs(principal @ unit))) > 10  # what friction does to F̂


def test_the_tt3000s_plane_in_joint_space_ignores_the_friction_torques(tt3000):
    """X = q: the normal is found on the only translational axis (joint 1 [m]); the friction
    torques on joints 2–3 [N m] and their 0.3 rad sweep never enter the fit."""
    task = ilic.JointSpace(tt3000)
    count = 600
    t = np.linspace(0.0, 3.0, count)
    q = np.column_stack([-0.02 - 0.005 * (1 + np.sin(2 * t)), 2.0 + 0.3 * t / 3, 1.6 - 0.2 * t])
    qd = np.gradient(q, t, axis=0)
    normal_force = 3000.0 * (-0.02 - q[:, 0])
    friction = 0.15 * normal_force[:, None] * np.array([0.62, 0.31])
    force = np.column_stack([normal_force, -friction])
    estimate = SurfaceIdentification().identify(task, q, qd, force, np.ones(count, bool))
    assert estimate.stiffness == pytest.approx(3000.0, rel=1e-9)
    assert np.array_equal(estimate.normal, [1.0, 0.0, 0.0])
    assert estimate.offset == pytest.approx(-0.02, abs=1e-12)


def test_when_it_cannot_identify_it_keeps_the_last_good_estimate_or_the_prior(position_task):
    x, xd, force, contact = sliding_on_a_plane([0.0, 0.0, 1.0])
    identification = SurfaceIdentification()
    good = identification.identify(position_task, x, xd, force, contact)
    few = np.zeros_like(contact)
    few[:5] = True
    kept = identification.identify(position_task, x, xd, force, few, good)
    assert kept.source == "kept" and kept.stiffness == good.stiffness
    assert "5 contact samples, fewer than 20" in kept.note
    flat = x.copy()
    flat[:, 2] = -1e-3  # no spread of the penetration: nothing to fit k on
    none = identification.identify(position_task, flat, xd, force, contact)
    assert none.source == "none" and none.stiffness == 0.0
    assert re.search("no spread of the penetration|an ill-posed fit", none.note)
    pulling = identification.identify(position_task, x, xd, -force, contact)
    assert pulling.source == "none"  # a surface that pulls is not identified
    with_prior = SurfaceIdentification(stiffness=5e3, normal=np.array([0.0, 0.0, 2.0]))
    prior = with_prior.identify(position_task, x, xd, force, few)
    assert prior.source == "prior" and prior.stiffness == 5e3
    assert np.array_equal(prior.normal, [0.0, 0.0, 1.0])
    noisy = identification.identify(position_task, x, xd, force + np.random.default_rng(3)
                                    .normal(0.0, 200.0, force.shape), contact, good)  # fmt: skip
    assert noisy.source == "kept" and "ill-posed fit" in noisy.note


def test_a_declared_normal_a_fixed_stiffness_and_none(position_task):
    x, xd, force, contact = sliding_on_a_plane([0.0, 0.6, 0.8])
    declared = SurfaceIdentification(normal=np.array([0.0, 0.6, 0.8]))
    estimate = declared.identify(position_task, x, xd, force, contact)
    assert np.allclose(estimate.normal, [0.0, 0.6, 0.8])
    assert estimate.stiffness == pytest.approx(1e4, rel=0.01)
    fixed = SurfaceIdentification.from_option("2500", np.array([0.0, 0.0, 1.0]))
    assert fixed.identify(position_task, x, xd, force, contact).matrix()[2, 2] == 2500.0
    assert SurfaceIdentification.from_option("none").identify(
        position_task, x, xd, force, contact).stiffness == 0.0  # fmt: skip
    back = SurfaceEstimate.from_dict(estimate.to_dict())
    assert back.stiffness == estimate.stiffness and np.array_equal(back.normal, estimate.normal)


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda: SurfaceIdentification(normal=np.zeros(3)),
         "contact normal must be a vector of non-zero length, got [0.0, 0.0, 0.0]"),
        (lambda: SurfaceIdentification(stiffness=-1.0), "contact stiffness must be > 0 N/m"),
        (lambda: SurfaceIdentification.from_option("0"), "contact stiffness must be > 0 N/m"),
        (lambda: SurfaceIdentification.from_option("soft"),
         "contact stiffness must be a stiffness [N/m], 'estimate' or 'none', got 'soft'"),
        (lambda: SurfaceIdentification("fixed"), "a fixed contact stiffness needs its value"),
    ],
)  # fmt: skip
def test_bad_identification_settings_name_what_is_wrong(make, message):
    with pytest.raises(InputError, match=re.escape(message)):
        make()


def test_a_declared_normal_must_be_a_direction_in_space(tt3000):
    task = ilic.JointSpace(tt3000)
    with pytest.raises(InputError, match=r"contact normal has components on joint2, which are "
                                         r"not translations \[m\]"):  # fmt: skip
        SurfaceIdentification(normal=np.array([1.0, 1.0, 0.0])).check_task(task)
    with pytest.raises(InputError, match="contact normal has 2 entries, the task 3 axes"):
        SurfaceIdentification(normal=np.array([1.0, 0.0])).check_task(task)
