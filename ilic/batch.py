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

import numpy as np

from ilic import fast_rollout
from ilic.errors import IlicError, InputError
from ilic.learning import UpdateLaw, new_history
from ilic.records import History, TrialRecord
from ilic.setup import Setup
from ilic.simulator import compiled_trial, finish_compiled_trial, run_trial, trial_inputs


def run_trials(
    setups: Sequence[Setup],
    feedforwards: Sequence[np.ndarray | None] | None = None,
    *,
    trial: int = 0,
    threads: int | None = None,
) -> list[TrialRecord]:
    """One trial of every setup; ``feedforwards[b]`` is m_k of setup b (default 0).

    ``threads`` (default: the number of cores) run the compiled loops. An error in any
    trial (bad input, divergence) is raised once the batch is done, naming ``setups[b]``.
    """
    if not setups:
        raise InputError("setups must not be empty")
    if feedforwards is None:
        feedforwards = [None] * len(setups)
    if len(feedforwards) != len(setups):
        raise InputError(
            f"need one feedforward per setup: {len(setups)} setups, {len(feedforwards)} "
            "feedforwards"
        )
    threads = threads or os.cpu_count() or 1
    if not isinstance(threads, int) or threads < 1:
        raise InputError(f"threads must be an integer >= 1, got {threads!r}")

    def named(b: int, error: IlicError) -> IlicError:
        return type(error)(f"setups[{b}]: {error}")

    inputs, jobs = {}, {}
    for b, (setup, m_k) in enumerate(zip(setups, feedforwards, strict=True)):
        try:
            inputs[b] = trial_inputs(setup, m_k, trial=trial)
        except IlicError as error:
            raise named(b, error) from error
        if fast_rollout.supports(setup, inputs[b].encoders_in_loop):
            jobs[b] = compiled_trial(setup, inputs[b], trial)
    with ThreadPoolExecutor(max_workers=threads) as pool:
        running = {b: pool.submit(job.run) for b, job in jobs.items()}
        records = []
        for b, setup in enumerate(setups):
            try:
                if b in running:
                    out = running[b].result()
                    records.append(finish_compiled_trial(setup, inputs[b], trial, out))
                else:
                    records.append(run_trial(setup, feedforwards[b], trial=trial))
            except IlicError as error:
                raise named(b, error) from error
    return records


def learn_many(
    setups: Sequence[Setup],
    laws: Sequence[UpdateLaw],
    trials: int,
    *,
    threads: int | None = None,
    progress: bool = False,
) -> list[History]:
    """:func:`ilic.learn` for every (setup, law) pair, all trials stepped together."""
    if len(laws) != len(setups):
        raise InputError(f"need one law per setup: {len(setups)} setups, {len(laws)} laws")
    if not isinstance(trials, int) or trials < 1:
        raise InputError(f"trials must be an integer >= 1, got {trials!r}")
    histories = [new_history(s, law) for s, law in zip(setups, laws, strict=True)]
    feedforwards: list[np.ndarray | None] = [None] * len(setups)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=trials, unit="trial", desc=f"learning x{len(setups)}")
    for k in range(trials):
        try:
            records = run_trials(setups, feedforwards, trial=k, threads=threads)
        except IlicError as e:
            for history in histories:
                history.failure = f"trial {k}: {e}"
            raise
        for b, record in enumerate(records):
            histories[b].append(record)
            feedforwards[b] = laws[b].update(record, setups[b].settings.sampling_rate)
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    return histories
