"""Time of one trial on the MuJoCo plant against the same trial on ilic's compiled loop,
measured in the same run, alternating, best of five rounds, on the ideal and on the realistic
plant (docs/mujoco_plant.md; the realistic one with its sensors), the TT3000 of Section 5
(3600 samples) and the Panda table task (1501 samples). Also the time MuJoCo's own steps
take in that trial (``mj_forward`` and ``mj_step`` alone, from Python, the same number of
calls), which is the part of the trial no Python could shorten, and the one-off build of the
MuJoCo plant (compile and contact probe). Prints one JSON line per robot and plant.

    python benchmarks/mujoco_trial.py
"""

from __future__ import annotations

import json
import platform
import time

import numpy as np
from _timing import best_of

from ilic.experiments import panda_table, tt3000_paper
from ilic.experiments.scenarios import with_engine, with_scenario
from ilic.sim import compiled
from ilic.sim.trial import run_trial

ROUNDS = 5


def mujoco_steps_alone(setup) -> float:
    """mj_forward + mj_step(nstep) per sample, from Python, as the trial calls them [s]."""
    import mujoco

    arm = setup.mujoco_arm
    data = mujoco.MjData(arm.model)
    q, v = setup.initial_state
    data.qpos[arm.qpos], data.qvel[arm.dof] = q, v
    start = time.perf_counter()
    for _ in range(setup.settings.samples):
        mujoco.mj_forward(arm.model, data)
        mujoco.mj_step(arm.model, data, nstep=arm.substeps)
    return time.perf_counter() - start


def main() -> None:
    machine = f"{platform.machine()} {platform.python_version()}"
    for make in (tt3000_paper, panda_table):
        for scenario in ("ideal", "realistic"):
            experiment = with_scenario(make(), scenario)
            on_ilic = experiment.setup
            start = time.perf_counter()
            on_mujoco = with_engine(experiment, "mujoco").setup
            on_mujoco.mujoco_arm  # noqa: B018  # the build: compile and probe
            build_s = time.perf_counter() - start
            assert compiled.supports(on_ilic)
            run_trial(on_mujoco)  # warm-up
            rounds = [
                [best_of(1, lambda s=s: run_trial(s)) for s in (on_ilic, on_mujoco)]
                for _ in range(ROUNDS)
            ]
            ilic_s, mujoco_s = (min(column) for column in zip(*rounds, strict=True))
            steps_s = min(mujoco_steps_alone(on_mujoco) for _ in range(3))
            print(json.dumps({
                "case": f"{experiment.name}_{scenario}_mujoco_trial",
                "samples": on_ilic.settings.samples,
                "mujoco_steps_per_sample": on_mujoco.mujoco_arm.substeps,
                "integrator": on_mujoco.plant.engine.integrator,
                "compiled_loop_s": round(ilic_s, 4),
                "mujoco_plant_s": round(mujoco_s, 4),
                "ratio": round(mujoco_s / ilic_s, 2),
                "mujoco_steps_alone_s": round(steps_s, 4),
                "share_in_mujoco": round(steps_s / mujoco_s, 2),
                "build_s": round(build_s, 3),
                "probe": {k: float(np.round(v, 6)) for k, v in
                          on_mujoco.mujoco_arm.probe.describe().items()},
                "machine": machine,
            }))  # fmt: skip


if __name__ == "__main__":
    main()
