"""What a trial leaves behind (TrialRecord) and a learning run's trials (History): save / load."""

from __future__ import annotations

import json
import os
import tempfile
import time
import zipfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from ilic.errors import HistoryError, InputError

#: Per-sample arrays of a trial, in the order they are saved.
TRIAL_ARRAYS = (
    "q", "v", "a", "x", "xd", "xdd", "force", "u", "m", "w", "w_measured", "contact",
)  # fmt: skip

NormKind = Literal["sup", "rms", "alpha"]


@dataclass(frozen=True)
class TrialRecord:
    """Everything a real controller would log in one trial, at each sample t_i.

    Joint space (N, n): q [rad|m], v = q̇, a = q̈, u (eq. 7 total), m (feedforward).
    Task space (N, m): x = X, xd = Ẋ, xdd = Ẍ, force = F (eq. 6), w (eq. 13 or 44, from the
    true state), w_measured (the w the learning law saw: from sensed signals when sensing
    is on, else equal to w). ``contact`` (N,) is True where the environment touches.
    """

    time: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    x: np.ndarray
    xd: np.ndarray
    xdd: np.ndarray
    force: np.ndarray
    u: np.ndarray
    m: np.ndarray
    w: np.ndarray
    w_measured: np.ndarray
    contact: np.ndarray

    @property
    def samples(self) -> int:
        return int(self.time.shape[0])


def norms(signal: np.ndarray, time: np.ndarray, kind: NormKind = "sup", alpha: float = 1.0):
    """Per-axis norm over a trial: sup |b|, RMS, or the α-norm sup e^{−αt}|b(t)| of eq. 19."""
    signal = np.asarray(signal, dtype=float)
    if kind == "sup":
        return np.abs(signal).max(axis=-2)
    if kind == "rms":
        return np.sqrt(np.mean(signal**2, axis=-2))
    if kind == "alpha":
        if not alpha > 0:
            raise InputError(f"alpha must be > 0, got {alpha}")
        weight = np.exp(-alpha * np.asarray(time))[:, None]
        return np.abs(signal * weight).max(axis=-2)
    raise InputError(f"norm kind must be 'sup', 'rms' or 'alpha', got {kind!r}")


def save_npz_atomically(path: str | os.PathLike, arrays: dict[str, np.ndarray]) -> Path:
    """np.savez to a temporary file beside ``path``, then rename: a reader never sees a
    half-written file, and a failure leaves any previous file untouched."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    try:
        with os.fdopen(handle, "wb") as stream:
            np.savez(stream, **arrays)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(temporary, 0o666 & ~umask)  # mkstemp makes 0600; these files are no secret
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
    return path


def load_npz_with_info(
    path: str | os.PathLike, info_name: str, missing: str, kind: str
) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """The arrays and the JSON document ``info_name`` of a file written by
    :func:`save_npz_atomically`. A missing file ("``missing`` not found"), a truncated or
    damaged one, or one without ``info_name`` is a HistoryError naming ``kind``."""
    path = Path(path)
    if not path.is_file():
        raise HistoryError(f"{missing} not found: {path}")
    try:
        with np.load(path, allow_pickle=False) as archive:
            arrays = {key: archive[key] for key in archive.files}
        if info_name not in arrays:
            raise HistoryError(f"{path} is not a valid {kind}: no {info_name} inside")
        info = json.loads(arrays.pop(info_name).tobytes().decode())
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as e:
        raise HistoryError(f"{path} is not a readable {kind} (truncated?): {e}") from e
    return arrays, info


class Checkpoints:
    """When a learning run saves its histories, one file each: a history file holds every
    trial, so saving after each of K trials writes O(K²) bytes, which outgrows the trials
    themselves once a trial takes tens of milliseconds.

    :meth:`after_trial` saves the histories that changed, unless less than
    ``(1 − share) / share`` times the last save's duration has passed since it ended: saving
    takes at most about ``share`` of the run, however many histories a sweep has (with
    ``share = 1`` it saves after every trial). :meth:`final` saves whatever is unsaved;
    callers run it at the end and on any error, Ctrl-C included, so only a process killed
    outright loses trials, those of the last interval.
    """

    def __init__(self, paths: Sequence[str | os.PathLike], share: float = 0.1) -> None:
        if not 0 < share <= 1:
            raise InputError(f"share must be in (0, 1], got {share}")
        self.paths, self.share = [Path(p) for p in paths], share
        self._saved: list[tuple[int, str | None] | None] = [None] * len(self.paths)
        self._next_save = 0.0  # time.monotonic() after which to save again

    def after_trial(self, histories: Sequence[History]) -> None:
        now = time.monotonic()
        if now >= self._next_save:
            self._save(histories, now)

    def final(self, histories: Sequence[History]) -> None:
        self._save(histories, time.monotonic())

    def _save(self, histories: Sequence[History], start: float) -> None:
        """Save every changed history; one that fails does not stop the others (the first
        OSError is raised once all are tried)."""
        if len(histories) != len(self.paths):
            raise InputError(f"{len(self.paths)} paths but {len(histories)} histories")
        failed: OSError | None = None
        for b, (history, path) in enumerate(zip(histories, self.paths, strict=True)):
            state = (len(history), history.failure)
            if state == self._saved[b]:
                continue
            try:
                history.save(path)
                self._saved[b] = state
            except OSError as error:
                failed = failed or error
        end = time.monotonic()
        self._next_save = end + (end - start) * (1 - self.share) / self.share
        if failed is not None:
            raise failed


class History:
    """The trials of a learning run, in order, with the run's description.

    ``metadata`` is JSON-serialisable (robot, task, impedance, gains, law, ...);
    ``reference`` holds arrays shared by every trial (time, X_d, Ẋ_d, Ẍ_d, q_d, q̇_d,
    and, where known, the ideal response X_e, F_e).
    """

    def __init__(self, metadata: dict[str, Any], reference: dict[str, np.ndarray]) -> None:
        self.metadata = json.loads(json.dumps(metadata))  # JSON-native, as after a load
        self.reference = {k: np.asarray(v) for k, v in reference.items()}
        self.trials: list[TrialRecord] = []
        self.failure: str | None = None

    def __len__(self) -> int:
        return len(self.trials)

    def __getitem__(self, k: int) -> TrialRecord:
        try:
            return self.trials[k]
        except IndexError:
            raise InputError(
                f"trial {k} does not exist: the history has trials 0..{len(self) - 1}"
            ) from None

    def append(self, record: TrialRecord) -> None:
        self.trials.append(record)

    @property
    def time(self) -> np.ndarray:
        return self.reference["time"]

    def stacked(self, name: str) -> np.ndarray:
        """One per-sample quantity over all trials, shape (K, N, ...)."""
        if name not in TRIAL_ARRAYS:
            raise InputError(f"unknown quantity {name!r}; quantities: {', '.join(TRIAL_ARRAYS)}")
        return np.stack([getattr(trial, name) for trial in self.trials])

    def error_norms(
        self, quantity: str = "w", kind: NormKind = "sup", alpha: float = 1.0
    ) -> np.ndarray:
        """Per trial and per axis norms, shape (K, m), of ``quantity``: ``w``, ``w_measured``,
        ``reference_error`` (X_d − X_k) or ``ideal_error`` (X_e − X_k)."""
        if quantity == "reference_error":
            signal = self.reference["x_ref"][None] - self.stacked("x")
        elif quantity == "ideal_error":
            if "x_ideal" not in self.reference:
                raise InputError("this history has no ideal response X_e")
            signal = self.reference["x_ideal"][None] - self.stacked("x")
        else:
            signal = self.stacked(quantity)
        return norms(signal, self.time, kind, alpha)

    # -- persistence ---------------------------------------------------------
    def save(self, path: str | os.PathLike) -> Path:
        """Write an .npz file (arrays) with JSON metadata, atomically (temp file + rename)."""
        path = Path(path)
        arrays: dict[str, np.ndarray] = {f"reference/{k}": v for k, v in self.reference.items()}
        for name in TRIAL_ARRAYS:
            if self.trials:
                arrays[f"trials/{name}"] = self.stacked(name)
        info = {"metadata": self.metadata, "trials": len(self), "failure": self.failure,
                "format": "ilic-history-1"}  # fmt: skip
        arrays["metadata.json"] = np.frombuffer(json.dumps(info).encode(), dtype=np.uint8)
        return save_npz_atomically(path, arrays)

    @classmethod
    def load(cls, path: str | os.PathLike) -> History:
        """Read a history written by :meth:`save`; a missing or damaged file is a HistoryError."""
        contents, info = load_npz_with_info(path, "metadata.json", "history file", "ilic history")
        reference = {
            k.removeprefix("reference/"): v
            for k, v in contents.items()
            if k.startswith("reference/")
        }
        history = cls(info["metadata"], reference)
        history.failure = info.get("failure")
        count = int(info["trials"])
        if count:
            missing = [n for n in TRIAL_ARRAYS if f"trials/{n}" not in contents]
            if missing:
                raise HistoryError(f"{path} is truncated: no trial arrays {', '.join(missing)}")
            stacks = {name: contents[f"trials/{name}"] for name in TRIAL_ARRAYS}
            for k in range(count):
                values = {name: stacks[name][k] for name in TRIAL_ARRAYS}
                history.append(TrialRecord(time=reference["time"], **values))
        return history
