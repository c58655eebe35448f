"""Many independent trials at once: a sweep over gains, seeds, initial errors or arms.

Each trial that the compiled loop supports (:func:`ilic.fast_rollout.supports`) runs it on
a pool of threads, one per core: the loop releases the GIL, so the trials' dynamics run in
parallel, while their inputs and records (Python, and the robots' shared Pinocchio data) are
made on the calling thread. Any other setup runs :func:`ilic.run_trial`'s reference loop,
one by one. The setups are independent: each has its own robot, gains, reference,
feedforward, environment and perturbations. Records equal :func:`ilic.run_trial`'s
(tests/test_batch.py).

A batch measured faster this way than stepping all trials together through Pinocchio's
``ModelPool`` / ``abaInParallel`` with the RK4 arithmetic in numpy (benchmarks/README.md).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from ilic import fast_rollout
from ilic.errors import IlicError, InputError
from ilic.learning import UpdateLaw, new_history, warn_on_mismatch
from ilic.records import Checkpoints, History, TrialRecord
from ilic.setup import Setup
from ilic.simulator import compiled_trial, finish_compiled_trial, reference_trial, trial_inputs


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
    outcomes = _run_each(setups, feedforwards, trial, threads)
    for b, outcome in enumerate(outcomes):
        if isinstance(outcome, IlicError):
            raise type(outcome)(f"setups[{b}]: {outcome}") from outcome
    return outcomes  # type: ignore[return-value]  # no errors left


def _run_each(
    setups: Sequence[Setup],
    feedforwards: Sequence[np.ndarray | None] | None,
    trial: int,
    threads: int | None,
) -> list[TrialRecord | IlicError]:
    """Each setup's record, or the IlicError its trial raised."""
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
        if fast_rollout.supports(setup, inputs[b].encoders_in_loop):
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
                    outcomes[b] = reference_trial(setup, inputs[b], trial)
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


def learn_many(
    setups: Sequence[Setup],
    laws: Sequence[UpdateLaw],
    trials: int,
    *,
    directory: str | os.PathLike | None = None,
    threads: int | None = None,
    progress: bool = False,
) -> list[History]:
    """:func:`ilic.learn` for every (setup, law) pair, the trials of all setups run together.

    A setup whose trial fails (e.g. diverges: a sweep over gains may well cross the stable
    range) gets ``history.failure`` and runs no further trials; the others go on. With
    ``directory`` each history is saved to ``directory/setup_{b:04d}.npz`` as
    :func:`ilic.learn` saves (:class:`ilic.records.Checkpoints`), so an interrupted sweep
    keeps every finished trial.
    """
    if len(laws) != len(setups):
        raise InputError(f"need one law per setup: {len(setups)} setups, {len(laws)} laws")
    if not isinstance(trials, int) or trials < 1:
        raise InputError(f"trials must be an integer >= 1, got {trials!r}")
    checkpoints = None
    if directory is not None:
        folder = Path(directory)
        folder.mkdir(parents=True, exist_ok=True)
        checkpoints = Checkpoints([folder / f"setup_{b:04d}.npz" for b in range(len(setups))])
    for b, (setup, law) in enumerate(zip(setups, laws, strict=True)):
        warn_on_mismatch(setup, law, f"setups[{b}]: ")
    histories = [new_history(s, law) for s, law in zip(setups, laws, strict=True)]
    feedforwards: list[np.ndarray | None] = [None] * len(setups)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=trials, unit="trial", desc=f"learning x{len(setups)}")
    try:
        for k in range(trials):
            going = [b for b, history in enumerate(histories) if history.failure is None]
            if not going:
                break
            outcomes = _run_each(
                [setups[b] for b in going], [feedforwards[b] for b in going], k, threads
            )
            for b, outcome in zip(going, outcomes, strict=True):
                if isinstance(outcome, IlicError):
                    histories[b].failure = f"trial {k}: {outcome}"
                    continue
                histories[b].append(outcome)
                try:
                    feedforwards[b] = laws[b].update(outcome, setups[b].settings.sampling_rate)
                except IlicError as error:
                    histories[b].failure = f"trial {k}: the learning update failed: {error}"
            if checkpoints is not None:
                checkpoints.after_trial(histories)
            if bar is not None:
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
        if checkpoints is not None:
            checkpoints.final(histories)
    return histories
