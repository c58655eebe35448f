"""Many independent trials at once: a sweep over gains, seeds, initial errors or arms.

Each trial that the compiled loop supports (:func:`ilic.sim.compiled.supports`) runs it on a
pool of threads, one per core: the loop releases the GIL, so the trials' dynamics run in
parallel, while their inputs and records (Python, and the robots' shared Pinocchio data) are
made on the calling thread. Any other setup runs :func:`ilic.sim.trial.engine_trial` (the
reference loop, or MuJoCo's trial for a plant on MuJoCo), one by one. The setups are
independent: each has its own robot, gains, reference,
feedforward, environment and perturbations. Records equal :func:`ilic.run_trial`'s
(tests/test_batch.py).

A batch measured faster this way than stepping all trials together through Pinocchio's
``ModelPool`` / ``abaInParallel`` with the RK4 arithmetic in numpy (benchmarks/README.md).
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from ilic.errors import IlicError, InputError
from ilic.sim import compiled
from ilic.sim.record import TrialRecord
from ilic.sim.setup import Setup
from ilic.sim.trial import compiled_trial, engine_trial, finish_compiled_trial
from ilic.sim.trial_inputs import trial_inputs


def run_trials(
    setups: Sequence[Setup],
    feedforwards: Sequence[np.ndarray | None] | None = None,
    *,
    trial: int = 0,
    threads: int | None = None,
) -> list[TrialRecord]:
    """One trial of every setup; ``feedforwards[b]`` is m_k of setup b (default 0).

    ``threads`` (default: the cores this process may use) run the compiled loops. An error in any
    trial (bad input, divergence) is raised once the batch is done, naming ``setups[b]``.
    """
    outcomes = run_each(setups, feedforwards, trial, threads)
    for b, outcome in enumerate(outcomes):
        if isinstance(outcome, IlicError):
            raise type(outcome)(f"setups[{b}]: {outcome}") from outcome
    return outcomes  # type: ignore[return-value]  # no errors left


def run_each(
    setups: Sequence[Setup],
    feedforwards: Sequence[np.ndarray | None] | None,
    trial: int,
    threads: int | None,
) -> list[TrialRecord | IlicError]:
    """Each setup's record, or the IlicError its trial raised."""
    for name, value in (("setups", setups), ("feedforwards", feedforwards)):
        if value is not None and (isinstance(value, str | bytes | Mapping)
                                  or not isinstance(value, Sequence | np.ndarray)):  # fmt: skip
            raise InputError(f"{name} must be a list (one per setup), got "
                             f"{type(value).__name__} {value!r}")  # fmt: skip
    if not setups:
        raise InputError("setups must not be empty")
    if feedforwards is None:
        feedforwards = [None] * len(setups)
    if len(feedforwards) != len(setups):
        raise InputError(
            f"need one feedforward per setup: {len(setups)} setups, {len(feedforwards)} "
            "feedforwards"
        )
    if threads is None:
        threads = available_cores()
    if not isinstance(threads, int) or threads < 1:
        raise InputError(f"threads must be an integer >= 1, got {threads!r}")
    outcomes: list[TrialRecord | IlicError | None] = [None] * len(setups)
    inputs, jobs = {}, {}
    for b, (setup, m_k) in enumerate(zip(setups, feedforwards, strict=True)):
        try:
            inputs[b] = trial_inputs(setup, m_k, trial=trial)
        except IlicError as error:
            outcomes[b] = error
            continue
        if compiled.supports(setup, inputs[b].encoders_in_loop):
            jobs[b] = compiled_trial(setup, inputs[b], trial)
    pool = ThreadPoolExecutor(max_workers=threads)
    try:
        running = {b: pool.submit(job.run) for b, job in jobs.items()}
        for b, setup in enumerate(setups):
            if outcomes[b] is not None:
                continue
            try:
                if b in running:
                    out = running[b].result()
                    outcomes[b] = finish_compiled_trial(setup, inputs[b], trial, out)
                else:
                    outcomes[b] = engine_trial(setup, inputs[b], trial)
            except IlicError as error:
                outcomes[b] = error
    finally:  # on Ctrl-C, drop the trials not started (those running finish: C++)
        pool.shutdown(wait=True, cancel_futures=True)
    return outcomes  # type: ignore[return-value]  # every entry is set


def available_cores() -> int:
    """The cores this process may run on (its CPU affinity, e.g. a container's share)."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1
