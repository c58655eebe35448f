"""One Cartesian contact trial on the Panda (7 joints, hand position) and the UR5 (6 joints,
full pose), and TT3000 trials of growing length, against the floor: Pinocchio alone for the
same forward dynamics and task kinematics evaluations, measured in the same run.

    python benchmarks/trial_arms.py
"""

from __future__ import annotations

import json
import time
from dataclasses import replace

import pinocchio as pin

from ilic.experiments import panda_table, tt3000_paper, ur5_table
from ilic.setup import TrialSettings
from ilic.simulator import run_trial


def seconds(function) -> float:
    start = time.perf_counter()
    function()
    return time.perf_counter() - start


def floor(setup, record, with_kinematics: bool) -> float:
    """ABA (+ forward kinematics, joint Jacobians, frame acceleration) per RK4 stage."""
    model, data = setup.robot.model, setup.robot.model.createData()
    evaluations = setup.settings.samples * 4 * setup.settings.substeps
    q, v, tau = record.q[10], record.v[10], record.u[10]
    frame = getattr(setup.task, "frame_id", None)

    def loop() -> None:
        for _ in range(evaluations):
            if with_kinematics:
                pin.forwardKinematics(model, data, q, v, 0 * v)
                pin.computeJointJacobians(model, data)
                pin.getFrameClassicalAcceleration(model, data, frame, pin.LOCAL_WORLD_ALIGNED)
            pin.aba(model, data, q, v, tau)

    return seconds(loop)


def main() -> None:
    for name, build in (("panda_table", panda_table), ("ur5_table", ur5_table)):
        experiment = build()
        setup = experiment.setup
        record = run_trial(setup)
        trial = seconds(lambda s=setup: run_trial(s))
        base = floor(setup, record, with_kinematics=True)
        print(json.dumps({"case": name, "joints": setup.robot.nv, "task": setup.task.label,
                          "samples": setup.settings.samples, "trial_s": round(trial, 3),
                          "pinocchio_floor_s": round(base, 3),
                          "ratio": round(trial / base, 2)}))  # fmt: skip
    base_setup = tt3000_paper().setup
    for samples in (900, 1800, 3600):
        setup = replace(base_setup, settings=TrialSettings(244.0, samples))
        record = run_trial(setup)
        trial = seconds(lambda s=setup: run_trial(s))
        print(json.dumps({"case": "tt3000_samples", "samples": samples,
                          "trial_s": round(trial, 3),
                          "ratio": round(trial / floor(setup, record, False), 2)}))  # fmt: skip


if __name__ == "__main__":
    main()
