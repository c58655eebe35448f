"""The plant on MuJoCo (docs/mujoco_plant.md): the user's URDF prepared for MuJoCo (``urdf``),
compiled with the plant's differences and the contact (``arm``), the surface placed and its
contact measured (``surface``), and the trial loop (``trial``)."""

from ilic.sim.mujoco_plant.arm import MujocoArm, mujoco_arm
from ilic.sim.mujoco_plant.surface import SurfaceProbe, WorldPlane
from ilic.sim.mujoco_plant.trial import mujoco_trial

__all__ = ["MujocoArm", "SurfaceProbe", "WorldPlane", "mujoco_arm", "mujoco_trial"]
