"""One point of a sweep, as a worker runs it: build the experiment from the file's content
and the text of the files it reads (never a pickled Pinocchio object), predict with the gain
checks, learn K trials (the compiled trial loop where it supports the setup), and return one
tidy row (docs/sweeps.md).

The row's outcome, from s_k = max_j sup|ŵ_kj| / sup|ŵ_0j| (trial k's impedance error as the
learner measures it, each axis relative to its own trial 0, the worst axis):

- ``diverged``: a trial diverged (:class:`~ilic.errors.DivergenceError`), or s_K > 1 after
  the last trial (learning left the error above its trial-0 level);
- ``monotonic``: s_{k+1} ≤ (1 + tolerance) s_k for every k (it never grew);
- ``converged_after_growth``: it grew at some trial and still ended below trial 0;
- ``error``: the point could not be computed (a value the experiment rejects, a bug, a
  point that killed the workers it ran on); ``reason`` says what happened.

Predicted before the run, on the nominal model along the reference: eq. 17's max p
(:func:`ilic.analysis.eq17.eq17_profile` of :func:`~ilic.analysis.eq17.eq17_gain`) and, for
a law with a static L (eq. 16), the worst per-trial factor of the monotonic-convergence
check (:func:`ilic.analysis.monotonic.monotonic_convergence`). The plant-inversion law has no
static L, so it has no monotonic prediction (null).
"""

from __future__ import annotations

import hashlib
import json
import os
import socket
import tempfile
import time
import traceback
import warnings
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ilic.errors import DivergenceError, IlicError
from ilic.laws.safeguard import Safeguard

#: What a point's learning run did (docs/sweeps.md says how each is decided).
OUTCOMES = ("monotonic", "converged_after_growth", "diverged", "error")
#: A trial-to-trial factor of the monotonic check up to 1 + this is no growth
#: (:attr:`ilic.analysis.monotonic.MonotonicityReport.tolerance`).
PREDICTION_TOLERANCE = 1e-6


@dataclass(frozen=True)
class PointTask:
    """What a worker gets for one point: the experiment file's content at the point
    (``data``; its paths are the driver's, replaced on the worker by the files it is sent),
    the point's values by axis, and where to save its history (None: not kept)."""

    sweep: str
    fingerprint: str
    index: int
    key: str
    values: dict[str, Any]
    data: dict[str, Any]
    growth_tolerance: float
    history: str | None = None


@dataclass(frozen=True)
class Curve:
    """sup |ŵ| and RMS ŵ per trial and task axis, (K, m), and what the row says of them."""

    sup: np.ndarray
    rms: np.ndarray

    @property
    def levels(self) -> np.ndarray:
        """s_k = max_j sup|ŵ_kj| / sup|ŵ_0j| over the axes with a non-zero trial 0 (K,)."""
        if not len(self.sup):
            return np.zeros(0)
        first = self.sup[0]
        used = first > 0
        if not used.any():
            return np.zeros(len(self.sup))
        return (self.sup[:, used] / first[used]).max(axis=1)

    def growth(self) -> tuple[float | None, int | None]:
        """(largest s_{k+1}/s_k, the trial k+1 where it happened); None with one trial."""
        levels = self.levels
        if len(levels) < 2:
            return None, None
        with np.errstate(divide="ignore", invalid="ignore"):
            ratios = np.where(levels[:-1] > 0, levels[1:] / levels[:-1], np.inf)
        k = int(np.argmax(ratios))
        return float(ratios[k]), k + 1

    def trials_to(self, reduction: float) -> int | None:
        """The first trial k with s_k ≤ 1/reduction (None: never)."""
        hits = np.flatnonzero(self.levels <= 1.0 / reduction)
        return int(hits[0]) if hits.size else None


def classify(curve: Curve, tolerance: float, failure: str | None) -> tuple[str, str | None]:
    """(outcome, reason) of a learning run (module docstring)."""
    levels = curve.levels
    if failure is not None:
        return "diverged", failure
    if not len(levels):
        return "error", "no trial ran"
    if not np.all(np.isfinite(levels)):
        return "diverged", "sup |ŵ| is not finite"
    largest, at = curve.growth()
    if levels[-1] > 1.0:
        return "diverged", (
            f"sup |ŵ| ended at {levels[-1]:.3g} x its trial-0 level after {len(levels)} trials"
        )
    if largest is not None and largest > 1.0 + tolerance:
        return "converged_after_growth", (
            f"sup |ŵ| grew {largest:.3g} x from trial {at - 1} to {at}, ended at "
            f"{levels[-1]:.3g} x its trial-0 level"
        )
    return "monotonic", None


# -- the worker's side ----------------------------------------------------------------------

#: Linearised loops this worker process has computed (the monotonic check's costly part),
#: by the setup they depend on; points that differ only in the law or the plant share one.
_LINEARIZATIONS: OrderedDict[str, Any] = OrderedDict()
_CACHED_LINEARIZATIONS = 32
#: Predictions this worker process has made, by the nominal setup and the law they depend
#: on: points that differ only in the plant (its errors, payload, friction, seeds) share them.
_PREDICTIONS: dict[str, tuple] = {}


def run_point(task: PointTask, files: dict[str, str]) -> dict[str, Any]:
    """Run one point and return its row; every error is caught and recorded in the row."""
    start, cpu = time.perf_counter(), time.process_time()
    row = _row_start(task)
    try:
        _compute(task, files, row)
    except Exception as e:  # a point that fails is recorded, the sweep goes on
        row["outcome"] = "error"
        row["reason"] = _error_text(e)
    row["seconds"] = time.perf_counter() - start
    row["cpu_seconds"] = time.process_time() - cpu  # below seconds: the core was shared
    return _finite(row)


def _row_start(task: PointTask) -> dict[str, Any]:
    row: dict[str, Any] = {"point": task.index, "key": task.key}
    row.update(task.values)
    row.update(outcome=None, reason=None, worker=f"{socket.gethostname()}:{os.getpid()}")
    return row


def _error_text(error: BaseException) -> str:
    if isinstance(error, IlicError):
        return f"{type(error).__name__}: {error}"
    frame = traceback.extract_tb(error.__traceback__)[-1] if error.__traceback__ else None
    where = f" (at {Path(frame.filename).name}:{frame.lineno})" if frame else ""
    return f"{type(error).__name__}: {error}{where}"


def _compute(task: PointTask, files: dict[str, str], row: dict[str, Any]) -> None:
    from ilic.experiments.experiment_file import ExperimentSpec, KeyLines, build_experiment
    from ilic.learning import learn, new_history
    from ilic.sim import compiled

    data = _localised(task.data, files)
    spec = ExperimentSpec(data, f"{task.sweep} point {task.index}", KeyLines(""))
    spec = spec.with_values({})  # checked like a file
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # e.g. meshes the worker does not have
        experiment = build_experiment(spec)
    setup, law = experiment.setup, experiment.law
    trials = int(data.get("trials", 25))
    row["compiled_loop"] = compiled.supports(setup)

    began = time.perf_counter()
    p, factor, frequency = _predictions(setup, law)
    row.update(eq17_max_p=p, predicted_factor=factor, predicted_frequency_hz=frequency)
    row["seconds_prediction"] = time.perf_counter() - began

    path = task.history
    history = new_history(setup, law, _ideal(setup) if path else None)
    history.metadata["experiment"] = {"name": experiment.name, "spec": experiment.spec}
    history.metadata["sweep"] = {"name": task.sweep, "point": task.index, "values": task.values}
    if path:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
    failure = None
    began = time.perf_counter()
    try:
        learn(setup, law, trials, path=path, history=history, progress=False,
              measurement=experiment.measurement, identification=experiment.identification,
              safeguard=experiment.safeguard or Safeguard(enabled=False))  # fmt: skip
    except DivergenceError as e:
        failure = f"DivergenceError: {e}"
    row["seconds_learning"] = time.perf_counter() - began
    if path:
        row["history"] = path
    _measure(history, setup, task, failure, row)


def _measure(history, setup, task: PointTask, failure: str | None, row: dict[str, Any]) -> None:
    """The row's measures of a learning run."""
    axes = tuple(setup.task.axis_names)
    count = len(history)
    row["trials_run"] = count
    if count:
        sup = history.error_norms("w_measured")
        rms = history.error_norms("w_measured", "rms")
    else:
        sup = rms = np.zeros((0, len(axes)))
    curve = Curve(sup, rms)
    outcome, reason = classify(curve, task.growth_tolerance, failure)
    largest, at = curve.growth()
    levels = curve.levels
    row.update(
        outcome=outcome, reason=reason,
        final_level=float(levels[-1]) if count else None,
        trials_to_10x=curve.trials_to(10.0), largest_growth=largest, growth_trial=at,
    )  # fmt: skip
    saturated = history.trials[-1].saturated if count else None
    share = None if saturated is None else np.asarray(saturated, dtype=bool).mean(axis=0)
    row["saturated_share"] = None if share is None else float(share.max())
    if outcome == "diverged" and share is not None and share.max() > 0:
        joint = setup.robot.joint_names[int(np.argmax(share))]
        row["reason"] = (f"{reason}; the actuators saturated on {share.max():.0%} of the last "
                         f"trial's samples ({joint})")  # fmt: skip
    for j, axis in enumerate(axes):
        row[f"first_sup_w[{axis}]"] = float(sup[0, j]) if count else None
        row[f"final_sup_w[{axis}]"] = float(sup[-1, j]) if count else None
        row[f"final_rms_w[{axis}]"] = float(rms[-1, j]) if count else None


def _predictions(setup, law) -> tuple[float | None, float | None, float | None]:
    """(eq. 17's max p, the monotonic check's worst factor, its frequency [Hz]) on the
    nominal model along the reference; None where a check does not apply to the law. The
    plant does not enter them, so they are kept by the nominal setup and the law."""
    from ilic.analysis.eq17 import eq17_gain, eq17_profile
    from ilic.analysis.linearization import linearize
    from ilic.analysis.monotonic import monotonic_convergence
    from ilic.laws.eq16 import LearningLaw

    described = setup.describe()
    described.pop("plant", None)  # the checks use the nominal model
    joint, task = setup.joint_samples, setup.task_samples  # the reference they run along
    arrays = [getattr(samples, name) for samples in (joint, task)
              for name in ("position", "velocity", "acceleration")]  # fmt: skip
    described["reference"] = hashlib.sha256(
        b"".join(np.ascontiguousarray(a).tobytes() for a in arrays)
    ).hexdigest()
    setup_key = _digest(described)
    law_described = law.describe()
    key = _digest([setup_key, law_described])
    if key in _PREDICTIONS:
        return _PREDICTIONS[key]
    try:
        gain = eq17_gain(law)
    except IlicError:
        return None, None, None
    # eq. 17, ‖I − L(M_m + M_E) J R⁻¹‖, has no PD gains in it: points that differ only in
    # K_p, K_v share it
    eq17_key = "eq17 " + _digest(
        [{k: v for k, v in described.items() if k not in ("Kp", "Kv")}, law_described]
    )
    p = _PREDICTIONS.get(eq17_key)
    if p is None:
        p = _kept(eq17_key, eq17_profile(setup, gain).max)
    if not isinstance(law, LearningLaw):
        return _kept(key, (p, None, None))
    linearization = _LINEARIZATIONS.get(setup_key)
    if linearization is None:
        linearization = KeptResponses(linearize(setup))
        _LINEARIZATIONS[setup_key] = linearization
        while len(_LINEARIZATIONS) > _CACHED_LINEARIZATIONS:
            _LINEARIZATIONS.popitem(last=False)
    else:
        _LINEARIZATIONS.move_to_end(setup_key)
    report = monotonic_convergence(setup, law, linearization=linearization)
    return _kept(key, (p, report.worst_factor, report.worst_frequency_hz))


def _digest(value: Any) -> str:
    return hashlib.sha256(json.dumps(value, sort_keys=True, default=repr).encode()).hexdigest()


def _kept(key: str, prediction: Any) -> Any:
    _PREDICTIONS[key] = prediction
    while len(_PREDICTIONS) > 4096:
        _PREDICTIONS.pop(next(iter(_PREDICTIONS)))
    return prediction


class KeptResponses:
    """A :class:`~ilic.analysis.linearization.Linearization` that keeps the frequency
    responses it computed: they depend on the setup only, not on the law, so the points of a
    sweep over the law's gains share them."""

    def __init__(self, linearization) -> None:
        self.linearization = linearization
        self.responses: dict[bytes, np.ndarray] = {}

    def __getattr__(self, name: str) -> Any:
        return getattr(self.linearization, name)

    def frequency_response(self, frequencies_hz: np.ndarray) -> np.ndarray:
        key = np.asarray(frequencies_hz, dtype=float).tobytes()
        if key not in self.responses:
            self.responses[key] = self.linearization.frequency_response(frequencies_hz)
        return self.responses[key]


def _ideal(setup):
    from ilic.sim.ideal_response import ideal_response

    try:
        return ideal_response(setup)
    except IlicError:
        return None


#: Files this worker process has written from the text it was sent, by content hash.
_WRITTEN: dict[str, Path] = {}


def _localised(data: dict[str, Any], files: dict[str, str]) -> dict[str, Any]:
    """The experiment's content with the files it reads written here from their text, and
    package folders this machine does not have dropped (meshes do not enter the dynamics)."""
    out = json.loads(json.dumps(data))
    for dotted, text in files.items():
        table, _, key = dotted.partition(".")
        if key not in out.get(table, {}):
            continue
        digest = hashlib.sha256(text.encode()).hexdigest()
        name = Path(out[table][key]).name
        written = _WRITTEN.get(f"{digest}/{name}")
        if written is None or not written.is_file():
            folder = Path(tempfile.gettempdir()) / f"ilic-sweep-{digest[:16]}"
            folder.mkdir(parents=True, exist_ok=True)
            written = folder / name
            partial = folder / f".{name}.{os.getpid()}"
            partial.write_text(text)
            os.replace(partial, written)
            _WRITTEN[f"{digest}/{name}"] = written
        out[table][key] = str(written)
    robot = out.get("robot", {})
    if "package_dirs" in robot:
        robot["package_dirs"] = [d for d in robot["package_dirs"] if Path(d).is_dir()]
    return out


def _finite(row: dict[str, Any]) -> dict[str, Any]:
    """Non-finite numbers as None (the results file and JSON are strict)."""
    out = {}
    for key, value in row.items():
        if isinstance(value, np.generic):
            value = value.item()
        if isinstance(value, float) and not np.isfinite(value):
            value = None
        out[key] = value
    return out
