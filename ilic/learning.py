"""Learning runs: trials on a plant, each followed by its law's update (eq. 16), saved as
they go — :func:`learn` for one setup, :func:`learn_many` for a sweep.

A run saves each finished trial to its history directory (:mod:`ilic.io.history`) and
stops on SIGINT, SIGTERM or SIGHUP by raising :class:`ilic.errors.Interrupted` once every
finished trial is on disk (:mod:`ilic.interruption`); ``Interrupted.saved`` says how many.
"""

from __future__ import annotations

import os
import sys
import warnings
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ilic import _validation as check
from ilic.errors import HistoryError, IlicError, InputError, Interrupted, SafeguardWarning
from ilic.interruption import stopping_on_signals
from ilic.io.history import PRECISIONS, Checkpoints, History, Precision, check_save_target
from ilic.io.logs import TrialLog
from ilic.laws.base import UpdateLaw, warn_on_mismatch
from ilic.laws.measurement import Measurement
from ilic.laws.safeguard import Safeguard
from ilic.laws.surface_identification import SurfaceIdentification
from ilic.learner import Learner, LearnerMemory, LearningStep
from ilic.limits import Limits
from ilic.sim.batch import run_each
from ilic.sim.record import TrialRecord
from ilic.sim.setup import Setup
from ilic.sim.trial import (
    run_trial,
)


def record_bytes(setup: Setup) -> int:
    """The memory of one trial's record [bytes]: joint arrays q, q̇, q̈, u, m, measured q,
    applied torque (N, n), task arrays X, Ẋ, Ẍ, F, w, ŵ, measured F (N, m) and the contact
    and saturation flags (N,), (N, n)."""
    samples, n, m = setup.settings.samples, setup.robot.nv, setup.task.dim
    return samples * (8 * (7 * n + 7 * m) + 1 + n)


def check_run(setup: Setup, law: UpdateLaw, trials: int, where: str = "") -> None:
    """Refuse a run's arguments of the wrong type, and a run whose trials would not fit in
    the memory budget (:func:`ilic._validation.within_budget`)."""
    check.instance(setup, Setup, f"{where}setup", "an ilic.Setup")
    if not (callable(getattr(law, "update", None)) and callable(getattr(law, "describe", None))):
        raise InputError(
            f"{where}law must be a learning law with update(measured_trial) and describe() "
            f"(e.g. ilic.LearningLaw), got {type(law).__name__} {law!r}"
        )
    check.within_budget(
        trials * record_bytes(setup),
        f"{trials} trials of {setup.settings.samples} samples x {setup.robot.nv} joints",
    )


def _check_trials(trials: object) -> int:
    if isinstance(trials, bool) or not isinstance(trials, int | np.integer) or trials < 1:
        raise InputError(f"trials must be an integer >= 1, got {trials!r}")
    return int(trials)


def _check_continues(history: History, setup: Setup) -> None:
    """A history continued by :func:`learn` must be this setup's: same robot joints, task
    axes and sample times."""
    check.instance(history, History, "history", "an ilic.History")
    meta = history.metadata
    mine = setup.describe()
    for key in ("joint_names", "axes", "samples", "sampling_rate"):
        if key in meta and meta[key] != mine[key]:
            raise HistoryError(
                f"the history to continue is not this setup's: its {key} are {meta[key]}, "
                f"the setup's {mine[key]}"
            )
    time_ = history.reference.get("time")
    if time_ is None or time_.shape != setup.settings.time.shape:
        raise HistoryError(
            f"the history to continue has {0 if time_ is None else time_.shape[0]} samples per "
            f"trial, the setup {setup.settings.samples}"
        )


def _ideal_key(setup: Setup) -> str:
    """What the ideal response of eqs. 21–22 depends on: the target impedance, the
    environment, the task reference on the grid, the error form (not the gains, the plant
    or the sensing)."""
    import hashlib

    digest = hashlib.blake2b(digest_size=12)
    described = setup.describe()
    for key in ("impedance", "environment", "environment_spec", "error_form", "task", "axes"):
        digest.update(repr(described.get(key)).encode())
    task = setup.task_samples
    for array in (setup.settings.time, task.position, task.velocity, task.acceleration):
        digest.update(np.ascontiguousarray(array).tobytes())
    if setup.desired_force is not None:
        digest.update(np.ascontiguousarray(setup.desired_force).tobytes())
    return digest.hexdigest()


def _stopped(stop: KeyboardInterrupt, saved: str) -> Interrupted:
    """The interruption to raise once the finished trials are saved, saying so."""
    if isinstance(stop, Interrupted):
        stop.saved = saved
        return stop
    import signal

    interrupted = Interrupted(signal.SIGINT, saved)
    interrupted.__cause__ = stop
    return interrupted


def _ideal(setup: Setup) -> Any | None:
    """The ideal response X_e, F_e (eqs. 21–22) for a new history, or None where it
    cannot be computed for this setup."""
    from ilic.sim.ideal_response import ideal_response

    try:
        return ideal_response(setup)
    except (IlicError, ValueError, ArithmeticError):  # e.g. an environment it cannot integrate
        return None


def new_history(setup: Setup, law: UpdateLaw, ideal: Any | None = None) -> History:
    """An empty history for a setup, with its references (and ideal response if given)."""
    joint, task = setup.joint_samples, setup.task_samples
    reference = {
        "time": setup.settings.time,
        "x_ref": task.position, "xd_ref": task.velocity, "xdd_ref": task.acceleration,
        "q_ref": joint.position, "v_ref": joint.velocity,
    }  # fmt: skip
    if ideal is not None:
        reference.update(x_ideal=ideal.position, xd_ideal=ideal.velocity, force_ideal=ideal.force)
    return History({**setup.describe(), "law": law.describe()}, reference)


def _final_save(checkpoints: Checkpoints, histories: Sequence[History]) -> None:
    """The save at the end of a run, on any exit; where it fails while an error is already
    on its way out, that error (the cause) goes on, not the save's."""
    pending = sys.exc_info()[1]
    try:
        checkpoints.final(histories)
    except OSError:
        if pending is None:
            raise


def learn(
    setup: Setup,
    law: UpdateLaw,
    trials: int,
    *,
    path: str | os.PathLike | None = None,
    feedforward: ArrayLike | None = None,
    history: History | None = None,
    progress: bool = True,
    trial_runner: Callable[[Setup, np.ndarray, int], TrialRecord] | None = None,
    measurement: Measurement | None = None,
    on_trial: Callable[[History], None] | None = None,
    precision: Precision = "double",
    identification: SurfaceIdentification | None = None,
    safeguard: Safeguard | None = None,
    limits: Limits | None = None,
) -> History:
    """Run ``trials`` trials, updating m by eq. 16 after each; m_0 = ``feedforward`` (default 0).

    After each trial the learner sees only its log (:class:`ilic.learner.Learner`: q after
    the encoders, F after the sensor, the m_k applied), estimated by ``measurement``
    (default :func:`ilic.learner.default_measurement`), the surface identified from it by
    ``identification`` and its own progress watched by ``safeguard`` (defaults:
    :mod:`ilic.laws.surface_identification`, :mod:`ilic.laws.safeguard`); the history keeps the
    true state, as ``w_measured`` the ŵ the learner computed, and in
    ``metadata["learning"]`` each trial's review (RMS and sup ŵ, the peak force, the surface
    identified, the learning rate, what the safeguard did: a :class:`SafeguardWarning` says
    so when it acts). With ``limits`` (docs/limits.md) every feedforward, m_0 included, is
    kept within them on the predicted trial, and a prediction that would still cross one stops
    the run before that trial with a :class:`ilic.errors.LimitError` (the finished trials kept).

    With ``path`` (a history directory; see :class:`ilic.io.history.History`) each finished
    trial is saved as the run goes (:class:`ilic.io.history.Checkpoints`), ``precision``
    as in :meth:`ilic.io.history.History.save` (exact float64 by default), and a new history
    gets the ideal response X_e, F_e (eqs. 21–22) where it can be computed. A failing run
    keeps every finished trial: a trial that fails (e.g. diverges) is recorded in
    ``history.failure`` and its error re-raised after saving; SIGINT, SIGTERM or SIGHUP raise
    :class:`ilic.errors.Interrupted` after saving, its ``saved`` naming what was kept.
    ``history`` continues an earlier run from its last trial's update.
    ``trial_runner`` replaces :func:`run_trial` (e.g. to add sensing).
    ``on_trial`` is called with the history after each finished trial (e.g. to show it in a
    browser).
    """
    trials = _check_trials(trials)
    check_run(setup, law, trials)
    check.boolean(progress, "progress")
    if on_trial is not None and not callable(on_trial):
        raise InputError(f"on_trial must be a function of the history, got {on_trial!r}")
    if measurement is not None:
        check.instance(measurement, Measurement, "measurement", "an ilic Measurement")
    if trial_runner is not None and not callable(trial_runner):
        raise InputError(f"trial_runner must be a function (setup, m, k) -> TrialRecord, got "
                         f"{type(trial_runner).__name__} {trial_runner!r}")  # fmt: skip
    if limits is not None:
        check.instance(limits, Limits, "limits", "an ilic Limits or None")
    if precision not in PRECISIONS:
        raise InputError(f"precision must be one of {', '.join(PRECISIONS)}, got {precision!r}")
    if path is not None:
        check.instance(path, str | os.PathLike, "path", "a path")
        check_save_target(path)
    runner = trial_runner or (lambda s, m, k: run_trial(s, m, trial=k))
    warn_on_mismatch(setup, law)
    learner = Learner.for_setup(setup, law, measurement, identification, safeguard, limits)
    if history is None:
        history = new_history(setup, law, _ideal(setup) if path is not None else None)
    else:
        _check_continues(history, setup)
    history.metadata.setdefault("learner", learner.describe())
    reviews = history.metadata.setdefault("learning", [])
    memory = LearnerMemory()
    if len(history):  # replay the learner over the trials so far: the same memory, m_k
        for record in history.trials:
            m_k = learner.step(TrialLog.from_record(record), memory).feedforward
        del reviews[len(history) :]
    else:
        start = None if feedforward is None else check.samples(
            feedforward, setup.settings.samples, setup.robot.nv, "feedforward")  # fmt: skip
        m_k, first = learner.first_feedforward(start)
        if first is not None:
            history.metadata["first_feedforward"] = first.to_dict()
    history.failure = None  # a continuation starts afresh
    start = len(history)
    checkpoints = None if path is None else Checkpoints([path], precision=precision)
    stop: KeyboardInterrupt | None = None
    with stopping_on_signals():
        bar = _progress(trials, progress)
        try:
            for k in range(start, start + trials):
                try:
                    record = runner(setup, m_k, k)
                except IlicError as e:
                    history.failure = f"trial {k}: {e}"
                    raise
                log = TrialLog.from_record(record)
                measured = learner.measure(log, previous=memory.surface)
                history.append(replace(record, w_measured=measured.w))
                step = learner.decide(measured, memory)
                reviews.append(step.review)
                _warn_on_action(step.action)
                if step.stopped is not None:  # trial k + 1 would cross a limit: it does not run
                    history.failure = f"before trial {k + 1}: {step.stopped}"
                if checkpoints is not None:
                    checkpoints.after_trial([history])
                if on_trial is not None:
                    on_trial(history)
                if step.stopped is not None:
                    step.stopped.history = history
                    raise step.stopped
                m_k = step.feedforward
                if bar is not None:
                    bar.set_postfix_str(_postfix(record), refresh=False)
                    bar.update(1)
        except KeyboardInterrupt as e:
            stop = e
        finally:
            if bar is not None:
                bar.close()
            if checkpoints is not None:
                _final_save(checkpoints, [history])
    if stop is not None:
        where = f"saved in {path}" if path is not None else "kept in memory (no path to save to)"
        raise _stopped(stop, f"{len(history)} finished trials {where}")
    return history


def next_feedforward(
    history: History, experiment: Any, trial: int = -1, override_limits: bool = False
) -> LearningStep:
    """m_{k+1} after trial k of a history, as :func:`learn` would hand it over: the
    experiment's learner replays trials 0..k from their logs (its surface estimates and the
    safeguard's memory as they were), and the limits it keeps are checked on the predicted
    trial k + 1 (a :class:`ilic.errors.LimitError` where it crosses one, unless
    ``override_limits``)."""
    k = trial % len(history)
    learner = Learner.for_setup(
        experiment.setup, experiment.law, experiment.measurement, experiment.identification,
        experiment.safeguard, experiment.limits,
    )  # fmt: skip
    if override_limits:
        learner = replace(learner, override_limits=True)
    memory = LearnerMemory()
    step = None
    for record in history.trials[: k + 1]:
        step = learner.step(TrialLog.from_record(record), memory)
    assert step is not None
    if step.stopped is not None:
        raise step.stopped
    return step


def _warn_on_action(action: dict[str, Any] | None, where: str = "") -> None:
    """One line when the safeguard acted (:class:`ilic.errors.SafeguardWarning`)."""
    if action is not None:
        warnings.warn(
            f"{where}after trial {action['trial']} learning grew ({action['reason']}): "
            f"{action['action']}",
            SafeguardWarning,
            stacklevel=3,
        )


def _postfix(record: TrialRecord) -> str:
    sup = np.abs(record.w).max(axis=0)
    return "sup|w| " + " ".join(f"{s:.3g}" for s in sup)


def _progress(total: int, enabled: bool):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, unit="trial", desc="learning", leave=True)


def learn_many(
    setups: Sequence[Setup],
    laws: Sequence[UpdateLaw],
    trials: int,
    *,
    directory: str | os.PathLike | None = None,
    threads: int | None = None,
    progress: bool = False,
    measurement: Measurement | None = None,
    precision: Precision = "double",
    identification: SurfaceIdentification | None = None,
    safeguard: Safeguard | None = None,
) -> list[History]:
    """:func:`ilic.learn` for every (setup, law) pair, the trials of all setups run together.

    A setup whose trial fails (e.g. diverges: a sweep over gains may well cross the stable
    range) gets ``history.failure`` and runs no further trials; the others go on. With
    ``directory`` each history is saved to the history directory ``directory/setup_{b:04d}``
    after every round of trials, as :func:`ilic.learn` saves (with the ideal response X_e,
    computed once for the setups that share their target, environment and reference), so an
    interrupted sweep (SIGINT, SIGTERM, SIGHUP: :class:`ilic.errors.Interrupted`) keeps every
    finished trial. Each setup learns from its trials' logs as :func:`ilic.learn` does, with
    ``measurement``, ``identification`` and ``safeguard``.
    """
    if isinstance(setups, Setup) or not isinstance(setups, Sequence):
        raise InputError(f"setups must be a list of ilic.Setup, got {type(setups).__name__}")
    if not isinstance(laws, Sequence):
        raise InputError(f"laws must be a list of learning laws, got {type(laws).__name__}")
    if len(laws) != len(setups):
        raise InputError(f"need one law per setup: {len(setups)} setups, {len(laws)} laws")
    trials = _check_trials(trials)
    check.boolean(progress, "progress")
    if not setups:
        raise InputError("setups must not be empty")
    for b, (setup, law) in enumerate(zip(setups, laws, strict=True)):
        check_run(setup, law, trials, f"setups[{b}]: ")
    total = sum(trials * record_bytes(s) for s in setups)
    check.within_budget(total, f"{trials} trials of {len(setups)} setups")
    if measurement is not None:
        check.instance(measurement, Measurement, "measurement", "an ilic Measurement")
    checkpoints = None
    if directory is not None:
        check.instance(directory, str | os.PathLike, "directory", "a path")
        paths = [Path(directory) / f"setup_{b:04d}" for b in range(len(setups))]
        for path in paths:
            check_save_target(path)
        checkpoints = Checkpoints(paths, precision=precision)
    for b, (setup, law) in enumerate(zip(setups, laws, strict=True)):
        warn_on_mismatch(setup, law, f"setups[{b}]: ")
    learners = [
        Learner.for_setup(s, law, measurement, identification, safeguard)
        for s, law in zip(setups, laws, strict=True)
    ]
    memories = [LearnerMemory() for _ in setups]
    ideals: dict[str, Any] = {}  # X_e depends on the target, environment and reference only
    if directory is not None:
        for setup in setups:
            key = _ideal_key(setup)
            if key not in ideals:
                ideals[key] = _ideal(setup)
    histories = [
        new_history(s, law, ideals.get(_ideal_key(s)) if directory is not None else None)
        for s, law in zip(setups, laws, strict=True)
    ]
    for history, learner in zip(histories, learners, strict=True):
        history.metadata["learner"] = learner.describe()
        history.metadata["learning"] = []
    feedforwards: list[np.ndarray | None] = [None] * len(setups)
    stop: KeyboardInterrupt | None = None
    with stopping_on_signals():
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=trials, unit="trial", desc=f"learning x{len(setups)}")
        try:
            for k in range(trials):
                going = [b for b, history in enumerate(histories) if history.failure is None]
                if not going:
                    break
                outcomes = run_each(
                    [setups[b] for b in going], [feedforwards[b] for b in going], k, threads
                )
                for b, outcome in zip(going, outcomes, strict=True):
                    if isinstance(outcome, IlicError):
                        histories[b].failure = f"trial {k}: {outcome}"
                        continue
                    record = outcome
                    try:
                        log = TrialLog.from_record(record)
                        measured = learners[b].measure(log, previous=memories[b].surface)
                        record = replace(record, w_measured=measured.w)
                        step = learners[b].decide(measured, memories[b])
                        feedforwards[b] = step.feedforward
                        histories[b].metadata["learning"].append(step.review)
                        _warn_on_action(step.action, f"setups[{b}]: ")
                    except IlicError as error:
                        histories[b].failure = f"trial {k}: the learning update failed: {error}"
                    histories[b].append(record)
                if checkpoints is not None:
                    checkpoints.after_trial(histories)
                if bar is not None:
                    bar.update(1)
        except KeyboardInterrupt as e:
            stop = e
        finally:
            if bar is not None:
                bar.close()
            if checkpoints is not None:
                _final_save(checkpoints, histories)
    if stop is not None:
        count = sum(len(h) for h in histories)
        where = f"saved in {directory}" if directory is not None else "kept in memory"
        raise _stopped(stop, f"{count} finished trials of {len(setups)} setups {where}")
    return histories
