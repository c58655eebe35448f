"""A sweep: a base experiment, fixed changes to it, and the axes it is mapped over
(docs/sweeps.md). Read from a sweep file (TOML) with :func:`read_sweep_file`, or made in
Python with :func:`make_sweep`.

A sweep file::

    name = "tt3000_map"
    experiment = "tt3000_eq16"      # a bundled experiment, or a file (relative to this one)
    trials = 20                     # K, the trials each point learns
    sampling = "grid"               # grid | random | latin_hypercube (then: points, seed)

    [set]                           # fixed changes to the experiment, as its own tables
    law.kind = "model_based"
    plant.scenario = "realistic"

    [[axis]]
    field = "gains.kp"
    index = 0
    scale = true
    low = 0.1
    high = 10.0
    count = 8
    log = true

Everything is checked before any point runs: an unknown key, an axis whose field the
experiment does not have (the message lists the fields), an empty axis, a value the
experiment file rejects.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ilic import _validation as check
from ilic.errors import BudgetError, ExperimentFileError, InputError, SweepError
from ilic.experiments.experiment_file import (
    BUNDLED_EXPERIMENTS,
    SCHEMA,
    ExperimentSpec,
    bundled_experiment,
    read_experiment_file,
)
from ilic.io.files import read_regular_file
from ilic.io.strict_json import toml_loads
from ilic.sweep.axis import Axis

#: How a sweep samples its axes: every combination, random points, a Latin hypercube.
SAMPLINGS = ("grid", "random", "latin_hypercube")
#: The version of the row format and the outcome rules (a results file records it).
FORMAT = "ilic-sweep-1"
#: Fields that name files: the workers get their text once per sweep, so no axis varies them.
FILE_FIELDS = ("robot.urdf", "robot.package_dirs", "reference.file")
#: Sweep files that ship with ilic (``ilic/sweep/files/``), by name.
BUNDLED_SWEEPS = ("tt3000_map",)
#: A trial-to-trial growth of sup |ŵ| up to this share counts as no growth (the realistic
#: rig's sensors make ŵ fluctuate by a few per cent at its floor).
GROWTH_TOLERANCE = 0.05
#: What one point holds while a sweep runs (its values, its key, its task and its row), for
#: the memory budget of a design.
POINT_BYTES = 4096

_KEYS = ("name", "experiment", "trials", "sampling", "points", "seed", "growth_tolerance",
         "results", "histories", "set", "axis", "notes")  # fmt: skip


def experiment_fields() -> list[str]:
    """Every field of the experiment-file format, ``table.key`` (docs/experiment_files.md)."""
    out = []
    for name, rule in SCHEMA.items():
        if isinstance(rule, dict):
            out += [f"{name}.{key}" for key in rule]
        elif name not in ("name", "notes"):
            out.append(name)
    return out


def bundled_sweep(name: str) -> Path:
    """Path of a bundled sweep file (:data:`BUNDLED_SWEEPS`)."""
    if name not in BUNDLED_SWEEPS:
        raise SweepError(f"no bundled sweep {name!r}; bundled: {', '.join(BUNDLED_SWEEPS)}")
    from importlib import resources

    return Path(str(resources.files("ilic.sweep") / "files" / f"{name}.toml"))


@dataclass(frozen=True)
class Sweep:
    """A checked sweep.

    ``base`` is the experiment with ``fixed`` and ``trials`` applied; ``experiment`` what the
    base was given as (a bundled name or a path); ``files`` the text of the files the base
    reads (its URDF, a CSV reference), which the workers get instead of paths;
    ``results`` and ``histories`` where the rows and (if asked) each point's history go.
    """

    name: str
    base: ExperimentSpec
    experiment: str
    axes: tuple[Axis, ...]
    trials: int
    fixed: dict[str, Any] = field(default_factory=dict)
    sampling: str = "grid"
    points: int | None = None
    seed: int = 0
    growth_tolerance: float = GROWTH_TOLERANCE
    results: Path | None = None
    histories: Path | None = None
    source: str = "<python>"
    files: dict[str, str] = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        where = self.source
        if not isinstance(self.name, str) or not self.name:
            raise SweepError(f"{where}: name must be a non-empty string, got {self.name!r}")
        try:
            check.folder_name(self.name, "name")
        except InputError as error:
            raise SweepError(f"{where}: name names the default results file out/NAME.parquet: "
                             f"{error}") from None  # fmt: skip
        if self.sampling not in SAMPLINGS:
            raise SweepError(f"{where}: sampling must be one of {', '.join(SAMPLINGS)}, got "
                             f"{self.sampling!r}")  # fmt: skip
        if not self.axes:
            raise SweepError(f"{where}: a sweep needs at least one [[axis]]")
        names = [axis.name for axis in self.axes]
        repeated = sorted({n for n in names if names.count(n) > 1})
        if repeated:
            raise SweepError(f"{where}: two axes are named {repeated[0]!r}; give one a name")
        if self.sampling == "grid":
            if self.points is not None:
                raise SweepError(f"{where}: points is for random and latin_hypercube sampling; "
                                 "a grid has the product of its axes' counts")  # fmt: skip
        elif not _positive_int(self.points):
            raise SweepError(f"{where}: {self.sampling} sampling needs points (an integer >= 1), "
                             f"got {self.points!r}")  # fmt: skip
        if not _positive_int(self.trials):
            raise SweepError(f"{where}: trials must be an integer >= 1, got {self.trials!r}")
        size = self.size()
        try:
            check.within_budget(size * POINT_BYTES, f"a sweep of {size} points")
        except BudgetError as e:
            raise SweepError(f"{where}: {e}") from None
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise SweepError(f"{where}: seed must be an integer >= 0, got {self.seed!r}")
        tolerance = self.growth_tolerance
        if (
            isinstance(tolerance, bool)
            or not isinstance(tolerance, int | float)
            or not (0 <= tolerance < 1)
        ):
            raise SweepError(f"{where}: growth_tolerance must be a number in [0, 1), got "
                             f"{tolerance!r}")  # fmt: skip
        fields = experiment_fields()
        for axis in self.axes:
            if axis.field not in fields:
                raise SweepError(
                    f"{where}: axis {axis.name!r}: {axis.field!r} is not a field of experiment "
                    f"{self.base.data['name']!r}; fields: {', '.join(fields)}"
                )
        for axis in self.axes:
            if axis.field in FILE_FIELDS:
                raise SweepError(
                    f"{where}: axis {axis.name!r}: {axis.field} names a file, which the workers "
                    "get as text once per sweep; sweep robots by robot.name, or run one sweep "
                    "per file"
                )
        # every value an axis takes is one the experiment accepts, with the others' first
        first = {a.name: a.values[0] if a.values is not None else a.low for a in self.axes}
        for axis in self.axes:
            values = axis.values if axis.values is not None else (axis.low, axis.high)
            for value in values:
                self.values_for({**first, axis.name: value})

    def size(self) -> int:
        """How many points the design has at most (a grid: the product of its axes' counts;
        duplicates not yet dropped), counted without making them."""
        if self.sampling != "grid":
            return int(self.points or 0)
        size = 1
        for axis in self.axes:
            size *= len(axis.values) if axis.values is not None else int(axis.count or 1)
        return size

    def check_budget(self) -> None:
        """Refuse, before any point runs, K trials of the base experiment that would not fit
        in the memory budget (every point would fail alike); a base that does not build is
        left to its points to report."""
        from ilic.errors import IlicError
        from ilic.experiments.experiment_file import build_experiment
        from ilic.learning import record_bytes

        try:
            setup = build_experiment(self.base).setup
        except IlicError:
            return
        try:
            check.within_budget(
                self.trials * record_bytes(setup),
                f"{self.trials} trials of {setup.settings.samples} samples x {setup.robot.nv} "
                "joints (each point's run)",
            )
        except BudgetError as e:
            raise SweepError(f"{self.source}: {e}") from None

    def check_values_build(self) -> None:
        """Refuse, before any point runs, an axis value that the experiment file accepts but
        that no experiment builds with (``trials = -1``, a control delay longer than the
        trial): the experiment of one point per distinct value of each axis (the other axes
        at their first values; a range's two ends) is built, without running a trial.
        SweepError names the axis and the value."""
        from ilic.errors import IlicError
        from ilic.experiments.experiment_file import build_experiment

        first = {a.name: a.values[0] if a.values is not None else a.low for a in self.axes}
        built: set[str] = set()
        for axis in self.axes:
            values = axis.values if axis.values is not None else (axis.low, axis.high)
            for value in values:
                point = {**first, axis.name: value}
                spec = self.experiment_at(point)
                key = json.dumps(spec.data, sort_keys=True, default=repr)
                if key in built:
                    continue
                try:
                    build_experiment(spec)
                except IlicError as e:
                    raise SweepError(f"{self.source}: axis {axis.name!r} = {value!r}: no "
                                     f"experiment builds with it: {e}") from None  # fmt: skip
                built.add(key)

    # -- the experiment at a point -----------------------------------------------------

    def values_for(self, point: Mapping[str, Any]) -> dict[str, Any]:
        """The experiment fields a point sets (``{axis name: value}``), checked like the
        experiment file's own; SweepError names the axis and the value."""
        data = self.base.data
        changes: dict[str, Any] = {}
        for axis in self.axes:
            if axis.name not in point:
                continue
            key, value = axis.resolve(_with(data, changes), point[axis.name])
            changes[key] = value
        try:
            self.base.with_values(changes)
        except ExperimentFileError as e:
            shown = ", ".join(f"{name} = {point[name]!r}" for name in point)
            raise SweepError(f"{self.source}: at {shown}: {e}") from e
        return changes

    def experiment_at(self, point: Mapping[str, Any]) -> ExperimentSpec:
        """The base experiment with a point's values."""
        return self.base.with_values(self.values_for(point))

    # -- identity ----------------------------------------------------------------------

    def identity(self) -> dict[str, Any]:
        """What makes two sweeps the same question, so that their points may share a results
        file: the base experiment (its files by content), K, the axes' fields and the outcome
        rule. Where the axes are sampled is not part of it: a finer grid adds points."""
        data = json.loads(json.dumps(self.base.data))
        robot = data.get("robot", {})
        robot.pop("package_dirs", None)
        for table, key in (("robot", "urdf"), ("reference", "file")):
            if key in data.get(table, {}):
                data[table][key] = "sha256:" + _sha256(self.files[f"{table}.{key}"])
        return {
            "format": FORMAT,
            "experiment": data,
            "axes": [axis.identity() for axis in self.axes],
            "growth_tolerance": self.growth_tolerance,
        }

    def fingerprint(self) -> str:
        """A short hash of :meth:`identity`."""
        return _sha256(json.dumps(self.identity(), sort_keys=True))[:16]

    def describe(self) -> dict[str, Any]:
        """JSON-serialisable description, kept in the results file."""
        return {
            "name": self.name, "experiment": self.experiment, "trials": self.trials,
            "fixed": self.fixed, "sampling": self.sampling, "points": self.points,
            "seed": self.seed, "growth_tolerance": self.growth_tolerance,
            "axes": [axis.describe() for axis in self.axes],
            "base": {"name": self.base.data["name"],
                     "scenario": self.base.get("plant", "scenario"),
                     "law": self.base.get("law", "kind")},
        }  # fmt: skip


def _positive_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and value >= 1


def _sha256(text: str) -> str:
    return hashlib.sha256(text.encode()).hexdigest()


def _with(data: Mapping[str, Any], changes: Mapping[str, Any]) -> dict[str, Any]:
    """``data`` with dotted ``changes`` applied (for axes on the same field)."""
    if not changes:
        return dict(data)
    out = json.loads(json.dumps(data))
    for dotted, value in changes.items():
        table, _, key = dotted.rpartition(".")
        (out.setdefault(table, {}) if table else out)[key] = value
    return out


def _flatten(table: Mapping[str, Any], where: str) -> dict[str, Any]:
    """A ``[set]`` table (the experiment file's tables, or dotted keys) as ``table.key``."""
    flat: dict[str, Any] = {}
    for name, value in table.items():
        rule = SCHEMA.get(name)
        if isinstance(rule, dict):
            if not isinstance(value, dict):
                raise SweepError(f"{where}: set.{name} must be a table of [{name}]'s keys, got "
                                 f"{value!r}")  # fmt: skip
            flat.update({f"{name}.{key}": item for key, item in value.items()})
        else:
            flat[name] = value
    return flat


def _base_experiment(experiment: str | os.PathLike | ExperimentSpec, folder: Path | None):
    """(the experiment spec, what it was given as) from a bundled name, a path or a spec."""
    if isinstance(experiment, ExperimentSpec):
        return experiment, experiment.source
    if not isinstance(experiment, str | os.PathLike):
        raise SweepError(f"experiment must be a bundled experiment's name or an experiment "
                         f"file, got {type(experiment).__name__} {experiment!r}")  # fmt: skip
    text = os.fspath(experiment)
    if text in BUNDLED_EXPERIMENTS:
        return read_experiment_file(bundled_experiment(text)), text
    path = Path(text).expanduser()
    if folder is not None and not path.is_absolute():
        path = folder / path
    if not path.is_file():
        raise SweepError(f"experiment {text!r} is neither a bundled experiment ("
                         f"{', '.join(BUNDLED_EXPERIMENTS)}) nor a file")  # fmt: skip
    return read_experiment_file(path), str(path)


def _files(spec: ExperimentSpec) -> dict[str, str]:
    """The text of the files an experiment reads, by ``table.key``."""
    files = {}
    for table, key in (("robot", "urdf"), ("reference", "file")):
        value = spec.get(table, key)
        if value is None:
            continue
        try:
            files[f"{table}.{key}"] = read_regular_file(value, f"{table}.{key}", SweepError,
                                                       factor=2).decode()  # fmt: skip
        except UnicodeDecodeError as e:
            raise SweepError(f"cannot read {table}.{key} {value}: {e}") from e
    return files


def make_sweep(
    name: str,
    experiment: str | os.PathLike | ExperimentSpec,
    axes: Sequence[Axis],
    *,
    trials: int | None = None,
    fixed: Mapping[str, Any] | None = None,
    sampling: str = "grid",
    points: int | None = None,
    seed: int = 0,
    growth_tolerance: float = GROWTH_TOLERANCE,
    results: str | os.PathLike | None = None,
    histories: str | os.PathLike | None = None,
    source: str = "<python>",
    folder: Path | None = None,
) -> Sweep:
    """A checked :class:`Sweep` of ``experiment`` (a bundled name, an experiment file or an
    :class:`~ilic.experiments.experiment_file.ExperimentSpec`) over ``axes``, with ``fixed``
    (``{"table.key": value}``) applied first; ``trials`` defaults to the experiment's."""
    if (
        isinstance(axes, str | Axis)
        or not isinstance(axes, Sequence)
        or not all(isinstance(axis, Axis) for axis in axes)
    ):
        raise SweepError(f"{source}: axes must be a list of ilic.sweep.Axis, got {axes!r}")
    if fixed is not None and not isinstance(fixed, Mapping):
        raise SweepError(f"{source}: fixed must be a mapping 'table.key' -> value, got {fixed!r}")
    for key, value in (("results", results), ("histories", histories)):
        if value is not None and not isinstance(value, str | os.PathLike):
            raise SweepError(f"{source}: {key} must be a path, got {type(value).__name__} "
                             f"{value!r}")  # fmt: skip
    spec, given = _base_experiment(experiment, folder)
    fixed = dict(fixed or {})
    fields = experiment_fields()
    unknown = [key for key in fixed if key not in fields]
    if unknown:
        raise SweepError(f"{source}: set: {unknown[0]!r} is not a field of experiment "
                         f"{spec.data['name']!r}; fields: {', '.join(fields)}")  # fmt: skip
    if "trials" in fixed:  # a change of K in [set] (or ilic sweep --set) wins
        trials = fixed["trials"]
    if trials is None:
        trials = int(spec.data.get("trials", 25))
    try:
        base = spec.with_values({**fixed, "trials": trials} if _positive_int(trials) else fixed)
    except ExperimentFileError as e:
        raise SweepError(f"{source}: set: {e}") from e
    return Sweep(
        name, base, given, tuple(axes), trials, fixed, sampling, points, seed, growth_tolerance,
        None if results is None else Path(results), None if histories is None else Path(histories),
        source, _files(base),
    )  # fmt: skip


def read_sweep_file(path: str | os.PathLike, fixed: Mapping[str, Any] | None = None) -> Sweep:
    """Read and check a sweep file (the module docstring; docs/sweeps.md), or a bundled
    sweep by name (:data:`BUNDLED_SWEEPS`); ``fixed`` (``{"table.key": value}``) is applied
    after the file's ``[set]``."""
    import tomllib

    if not isinstance(path, str | os.PathLike):
        raise SweepError(f"a sweep file must be a path or a bundled sweep's name, got "
                         f"{type(path).__name__} {path!r}")  # fmt: skip
    text_path = os.fspath(path)
    file = bundled_sweep(text_path) if text_path in BUNDLED_SWEEPS else Path(text_path)
    if not os.path.lexists(file):
        raise SweepError(f"sweep file not found: {file} (bundled sweeps: "
                         f"{', '.join(BUNDLED_SWEEPS)})")  # fmt: skip
    try:
        data = toml_loads(read_regular_file(file, "sweep file", SweepError).decode("utf-8"))
    except UnicodeDecodeError as e:
        raise SweepError(f"{file} is not a text (UTF-8) sweep file: byte {e.start} is "
                         f"{e.object[e.start]:#x}") from None  # fmt: skip
    except OSError as e:
        raise SweepError(f"cannot read sweep file {file}: {e}") from e
    except tomllib.TOMLDecodeError as e:
        raise SweepError(f"{file}: not valid TOML: {e}") from e
    where = str(file)
    unknown = [key for key in data if key not in _KEYS]
    if unknown:
        raise SweepError(f"{where}: unknown key {unknown[0]!r}; keys: {', '.join(_KEYS)}")
    for key in ("name", "experiment"):
        if key not in data:
            raise SweepError(f"{where}: missing key {key}")
    axes_tables = data.get("axis", [])
    if not isinstance(axes_tables, list) or not all(isinstance(t, dict) for t in axes_tables):
        raise SweepError(f"{where}: axes are [[axis]] tables")
    axes = [Axis.from_table(table, f"{where}: axis {i + 1}") for i, table in
            enumerate(axes_tables)]  # fmt: skip
    folder = file.resolve().parent
    table = data.get("set", {})
    if not isinstance(table, dict):
        raise SweepError(f"{where}: set must be a table [set]")

    def local(key: str) -> Path | None:
        value = data.get(key)
        if value is None or value is False:
            return None
        if not isinstance(value, str):
            raise SweepError(f"{where}: {key} must be a path, got {value!r}")
        result = Path(value).expanduser()
        return result if result.is_absolute() else folder / result

    return make_sweep(
        data["name"], data["experiment"], axes, trials=data.get("trials"),
        fixed={**_flatten(table, where), **dict(fixed or {})},
        sampling=data.get("sampling", "grid"),
        points=data.get("points"), seed=data.get("seed", 0),
        growth_tolerance=data.get("growth_tolerance", GROWTH_TOLERANCE),
        results=local("results"), histories=local("histories"), source=where, folder=folder,
    )  # fmt: skip
