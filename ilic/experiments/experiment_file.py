"""Experiment files: an experiment as a TOML file (docs/experiment_files.md), read with
Python's ``tomllib``, checked key by key, and built into an :class:`Experiment`.

An unknown key, a value of the wrong type, a missing field or a value the built objects
reject is an :class:`~ilic.errors.ExperimentFileError` naming the file, the key and its
line. Paths in a file (``robot.urdf``, ``reference.file``) are relative to the file's
folder. The files that ship with ilic (``tt3000``, ``tt3000_eq16``, ``panda_table``,
``ur5_table``) are in ``ilic/experiments/files/`` (:func:`bundled_experiment`).
"""

from __future__ import annotations

import copy
import os
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from ilic import _validation as check
from ilic.errors import BudgetError, ExperimentFileError, IlicError

#: The [law] kinds (:data:`ilic.laws.specs.LAW_KINDS`, written out so that reading a file
#: imports no law; tests/test_experiment_files.py checks they agree).
LAW_KINDS = ("model_based", "plant_inversion", "constant", "norm_optimal", "tracking", "pd")
#: The experiment files that ship with ilic, by name.
BUNDLED_EXPERIMENTS = ("tt3000", "tt3000_eq16", "panda_table", "ur5_table")

_NUMBER = (int, float)

_LEARNING = ("model_based", "plant_inversion", "constant", "norm_optimal", "tracking")
_LEADING = ("model_based", "plant_inversion", "constant", "norm_optimal")
_PLANE = ("plane",)
#: Settings that some kinds only read: table → (the key that picks the kind, its default,
#: {key: the kinds that read it}). A key the chosen kind does not read is refused.
TABLE_KINDS: dict[str, tuple[str, str | None, dict[str, tuple[str, ...]]]] = {
    "task": ("kind", None, dict.fromkeys(("frame", "start", "posture"), ("position", "pose"))),
    "reference": ("kind", None, {
        **dict.fromkeys(("waypoints", "duration", "time_scale"), ("waypoints",)),
        "file": ("csv",),
    }),
    "gains": ("design", None, {
        "kp": ("given",), "kv": ("given",), "at": ("matched", "gravity"), "max_sag": ("gravity",),
    }),
    "environment": ("kind", None, dict.fromkeys(
        ("axis", "normal", "offset", "stiffness", "damping", "mass"), _PLANE)),
    "law": ("kind", None, {
        "L": ("constant",),
        "gamma": ("model_based", "plant_inversion", "tracking"),
        "q_cutoff": _LEARNING, "q_order": _LEARNING, "lead": _LEADING,
        **dict.fromkeys(("regularization", "null_space_weight", "error_weight", "change_weight",
                         "size_weight"), ("norm_optimal",)),
    }),
    "learner": ("differentiation", "fft",
                dict.fromkeys(("derivative_cutoff", "end_window", "end_degree"), ("fft",))),
}  # fmt: skip
#: [law] settings that belong to some kinds only: key → the kinds that take it.
KIND_KEYS = TABLE_KINDS["law"][2]
#: Keys read only beside another: key → (the key it needs, the value that key must not have;
#: None: the key must be given).
NEEDS = {
    "law.q_order": ("law.q_cutoff", None),
    "learner.contact_normal": ("learner.contact_stiffness", "none"),
    **{f"learner.safeguard_{key}": ("learner.safeguard", False)
       for key in ("growth", "patience", "reduction", "floor", "start")},
}  # fmt: skip


def bundled_experiment(name: str) -> Path:
    """Path of a bundled experiment file (:data:`BUNDLED_EXPERIMENTS`)."""
    if name not in BUNDLED_EXPERIMENTS:
        raise ExperimentFileError(
            f"name: no bundled experiment {name!r}; bundled: {', '.join(BUNDLED_EXPERIMENTS)}"
        )
    return Path(str(resources.files("ilic.experiments") / "files" / f"{name}.toml"))


# ----------------------------------------------------------------------------- schema

Check = Callable[[Any], bool]


@dataclass(frozen=True)
class Key:
    """One key of the format: what its value must be, and whether it is required."""

    expected: str  # in words, for messages
    valid: Check
    required: bool = False
    choices: tuple[str, ...] = ()


def _is_number(value: Any) -> bool:
    return isinstance(value, _NUMBER) and not isinstance(value, bool)


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _numbers(value: Any) -> bool:
    return isinstance(value, list) and len(value) > 0 and all(_is_number(v) for v in value)


def _matrix(value: Any) -> bool:
    """A number (s·I), a list (a diagonal) or a list of equal-length lists (a matrix)."""
    if _is_number(value) or _numbers(value):
        return True
    return (
        isinstance(value, list)
        and len(value) > 0
        and all(_numbers(row) for row in value)
        and len({len(row) for row in value}) == 1
    )


def _rows(value: Any) -> bool:
    return (
        isinstance(value, list)
        and len(value) >= 2
        and all(_numbers(row) for row in value)
        and len({len(row) for row in value}) == 1
    )


def _cutoffs(value: Any) -> bool:
    if _is_number(value):
        return True
    return (
        isinstance(value, list)
        and len(value) > 0
        and all(_is_number(v) or v == "none" for v in value)
    )


def _strings(value: Any) -> bool:
    return isinstance(value, list) and all(isinstance(v, str) for v in value)


def _lock(value: Any) -> bool:
    if _strings(value):
        return True
    return isinstance(value, dict) and all(_is_number(v) for v in value.values())


STRING = Key("a non-empty string", lambda v: isinstance(v, str) and v.strip() != "")
TEXT = Key("a string", lambda v: isinstance(v, str))
NUMBER = Key("a number", _is_number)
INTEGER = Key("an integer", _is_int)
BOOLEAN = Key("true or false", lambda v: isinstance(v, bool))
NUMBERS = Key("a list of numbers", _numbers)
MATRIX = Key("a number, a list (a diagonal) or a list of rows (a matrix)", _matrix)
CUTOFFS = Key('a cutoff [Hz] or a list of them ("none" for an axis not filtered)', _cutoffs)


def _choice(*names: str, required: bool = False) -> Key:
    return Key(
        "one of " + ", ".join(repr(n) for n in names),
        lambda v: isinstance(v, str) and v in names,
        required,
        names,
    )


def _required(key: Key) -> Key:
    return Key(key.expected, key.valid, True, key.choices)


SCHEMA: dict[str, Any] = {
    "name": _required(STRING),
    "notes": TEXT,
    "trials": INTEGER,
    "robot": {
        "name": STRING,
        "urdf": STRING,
        "lock": Key("a list of joint names, or a table joint = value", _lock),
        "armature": NUMBERS,
        "package_dirs": Key("a list of folders", lambda v: _strings(v) and all(v)),
    },
    "task": {
        "kind": _choice("joint", "position", "pose", required=True),
        "frame": STRING,
        "start": Key(
            "a posture name or a list of joint values",
            lambda v: (isinstance(v, str) and v.strip() != "") or _numbers(v),
        ),  # fmt: skip
        "posture": BOOLEAN,
    },
    "reference": {
        "kind": _choice("paper", "waypoints", "csv", required=True),
        "waypoints": Key("a list of rows [t, x_1, ..., x_d] (at least two)", _rows),
        "duration": NUMBER,
        "time_scale": NUMBER,
        "file": STRING,
    },
    "target": {
        "inertia": _required(MATRIX),
        "damping": MATRIX,
        "stiffness": MATRIX,
        "natural_frequency": NUMBER,
        "damping_ratio": NUMBER,
    },
    "gains": {
        "design": _choice("given", "matched", "gravity", required=True),
        "kp": MATRIX,
        "kv": MATRIX,
        "at": NUMBER,
        "max_sag": Key("a number or a list of numbers", lambda v: _is_number(v) or _numbers(v)),
    },
    "environment": {
        "kind": _choice("none", "plane", required=True),
        "axis": STRING,
        "normal": NUMBERS,
        "offset": NUMBER,
        "stiffness": NUMBER,
        "damping": NUMBER,
        "mass": NUMBER,
    },
    "law": {
        "kind": _choice(*LAW_KINDS, required=True),
        "gamma": NUMBER,
        "L": MATRIX,
        "q_cutoff": CUTOFFS,
        "q_order": INTEGER,
        "lead": INTEGER,
        "regularization": NUMBER,
        "null_space_weight": NUMBER,
        "error_weight": MATRIX,
        "change_weight": MATRIX,
        "size_weight": MATRIX,
    },
    "sensing": {
        "encoder_resolution": Key("a list of numbers (0: exact)", _numbers),
        "force_noise": NUMBERS,
        "force_bias": NUMBERS,
        "velocity_cutoff": NUMBER,
        "seed": INTEGER,
    },
    "learner": {
        "differentiation": _choice("fft", "central"),
        "derivative_cutoff": CUTOFFS,
        "contact_threshold": NUMBER,
        "filter_force": BOOLEAN,
        "end_window": Key(
            "a number, or a list of one per task axis", lambda v: _is_number(v) or _numbers(v)
        ),
        "end_degree": Key(
            "an integer, or a list of one per task axis",
            lambda v: _is_int(v) or (isinstance(v, list) and v and all(_is_int(d) for d in v)),
        ),
        "contact_stiffness": Key(
            "a stiffness [N/m], 'estimate' or 'none'",
            lambda v: (_is_number(v) and v > 0) or v in ("estimate", "none"),
        ),
        "contact_normal": Key(
            "a list of numbers (one per task axis) or 'surface' (the [environment]'s)",
            lambda v: _numbers(v) or v == "surface",
        ),
        "safeguard": BOOLEAN,
        "safeguard_growth": NUMBER,
        "safeguard_patience": INTEGER,
        "safeguard_reduction": NUMBER,
        "safeguard_floor": NUMBER,
        "safeguard_start": INTEGER,
    },
    "plant": {
        "scenario": _choice("ideal", "realistic"),
        "payload": NUMBER,
        "payload_frame": STRING,
        "mass_scale": NUMBER,
        "friction_scale": NUMBER,
        "delay": INTEGER,
        "hunt_crossley_alpha": NUMBER,
        "initial_state_bound": NUMBER,
        "dynamics_bound": NUMBER,
        "noise_bound": NUMBER,
        "seed": INTEGER,
        "engine": _choice("ilic", "mujoco"),
        "surface_friction": NUMBER,
        "contact_frame": STRING,
        "contact_geometry": _choice("sphere", "link"),
        "contact_radius": NUMBER,
        "integrator": _choice("RK4", "implicitfast", "implicit", "Euler"),
        "mujoco_substeps": INTEGER,
        "mujoco_impedance": NUMBER,
    },
    "limits": {
        "effort": Key("'urdf', a number or a list of one per joint",
                      lambda v: v == "urdf" or _is_number(v) or _numbers(v)),
        "effort_margin": NUMBER,
        "torque_rate": Key("a number or a list of one per joint",
                           lambda v: _is_number(v) or _numbers(v)),
        "contact_force": NUMBER,
        "joint_margin": Key("a number or a list of one per joint",
                            lambda v: _is_number(v) or _numbers(v)),
        "feedforward_step": Key("a number or a list of one per joint",
                                lambda v: _is_number(v) or _numbers(v)),
        "mode": _choice("keep", "check"),
    },
    "trial": {
        "sampling_rate": _required(NUMBER),
        "samples": INTEGER,
        "substeps": INTEGER,
    },
}
REQUIRED_TABLES = ("robot", "task", "reference", "target", "gains", "law", "trial")


# ----------------------------------------------------------------------------- reading


class KeyLines:
    """Line of each key of a TOML text (dotted path → line), by a scan of its table
    headers and ``key =`` lines; keys inside inline tables take their table's line."""

    HEADER = re.compile(r"^\s*\[\[?\s*([^\]]+?)\s*\]\]?\s*(#.*)?$")
    ASSIGN = re.compile(r"^\s*([A-Za-z0-9_\-\"'. ]+?)\s*=")

    def __init__(self, text: str) -> None:
        self.lines: dict[str, int] = {}
        table: list[str] = []
        depth = 0  # inside a multi-line array or string: no keys there
        for number, line in enumerate(text.splitlines(), start=1):
            stripped = line.split("#", 1)[0] if '"' not in line else line
            if depth == 0:
                header = self.HEADER.match(line)
                if header:
                    table = [p.strip().strip("\"'") for p in header.group(1).split(".")]
                    self.lines.setdefault(".".join(table), number)
                    continue
                assign = self.ASSIGN.match(line)
                if assign:
                    key = [p.strip().strip("\"'") for p in assign.group(1).split(".")]
                    self.lines.setdefault(".".join([*table, *key]), number)
            depth += stripped.count("[") - stripped.count("]")
            depth = max(depth, 0)

    def of(self, path: str) -> int | None:
        while path:
            if path in self.lines:
                return self.lines[path]
            path = path.rpartition(".")[0]
        return None


@dataclass(frozen=True)
class ExperimentSpec:
    """A checked experiment file: its contents (paths made absolute), where it came from,
    and the line of each key (for the messages of errors found while building)."""

    data: dict[str, Any]
    source: str  # the file's path, or "<name>" for text
    lines: KeyLines

    def error(self, key: str, message: str) -> ExperimentFileError:
        line = self.lines.of(key)
        where = f"{self.source}, line {line}" if line else self.source
        return ExperimentFileError(f"{where}: {key}: {message}")

    def get(self, table: str, key: str, default: Any = None) -> Any:
        return self.data.get(table, {}).get(key, default)

    def with_values(self, values: Mapping[str, Any]) -> ExperimentSpec:
        """A copy with ``{"table.key": value}`` replaced (checked like the file's own). A new
        kind (``law.kind``, ``gains.design``, ...) drops the settings that the new kind does
        not read (:data:`TABLE_KINDS`) unless they are given anew."""
        data = copy.deepcopy(self.data)
        for table, (kind_key, default, keys) in TABLE_KINDS.items():
            kind = values.get(f"{table}.{kind_key}")
            if kind is None or kind == data.get(table, {}).get(kind_key, default):
                continue
            for key, kinds in keys.items():
                if kind not in kinds and f"{table}.{key}" not in values:
                    data.get(table, {}).pop(key, None)
        for dotted, value in values.items():
            table, _, key = dotted.rpartition(".")
            (data.setdefault(table, {}) if table else data)[key] = value
        _check(data, self.source, self.lines)
        return ExperimentSpec(data, self.source, self.lines)


def read_experiment_file(path: str | os.PathLike) -> ExperimentSpec:
    """Read and check an experiment file (:class:`ExperimentSpec`)."""
    if not isinstance(path, str | os.PathLike) or not os.fspath(path):
        raise ExperimentFileError(f"an experiment file must be a path, got "
                                  f"{type(path).__name__} {path!r}")  # fmt: skip
    file = Path(path)
    if file.is_dir():
        raise ExperimentFileError(f"{file} is a directory, not an experiment file (.toml)")
    from ilic.io.files import read_regular_file

    try:
        text = read_regular_file(file, "experiment file", ExperimentFileError).decode("utf-8")
    except UnicodeDecodeError as e:
        raise ExperimentFileError(f"{file} is not a text (UTF-8) experiment file: byte "
                                  f"{e.start} is {e.object[e.start]:#x}") from None  # fmt: skip
    except OSError as e:
        raise ExperimentFileError(f"cannot read experiment file {file}: {e}") from e
    return parse_experiment(text, str(file), base=file.resolve().parent)


def parse_experiment(text: str, source: str = "<text>", base: Path | None = None) -> ExperimentSpec:
    """Parse and check the text of an experiment file; relative paths are taken from
    ``base`` (default: the working directory)."""
    import tomllib

    from ilic.io.strict_json import toml_loads

    if not isinstance(text, str):
        raise ExperimentFileError(f"an experiment file's text must be a str, got "
                                  f"{type(text).__name__}")  # fmt: skip
    try:
        data = toml_loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ExperimentFileError(f"{source}: not valid TOML: {e}") from e
    lines = KeyLines(text)
    _check(data, source, lines)
    folder = Path.cwd() if base is None else base
    for table, key in (("robot", "urdf"), ("reference", "file")):
        value = data.get(table, {}).get(key)
        if value is not None and not Path(value).expanduser().is_absolute():
            data[table][key] = str((folder / Path(value).expanduser()).resolve())
    dirs = data.get("robot", {}).get("package_dirs")
    if dirs:
        data["robot"]["package_dirs"] = [str((folder / Path(d).expanduser()).resolve())
                                         for d in dirs]  # fmt: skip
    return ExperimentSpec(data, source, lines)


def _check(data: dict[str, Any], source: str, lines: KeyLines) -> None:
    def fail(key: str, message: str) -> ExperimentFileError:
        line = lines.of(key)
        where = f"{source}, line {line}" if line else source
        return ExperimentFileError(f"{where}: {message}")

    for name, value in data.items():
        if name not in SCHEMA:
            known = ", ".join(SCHEMA)
            raise fail(name, f"unknown key {name!r}; keys: {known}")
        rule = SCHEMA[name]
        if isinstance(rule, dict):
            if not isinstance(value, dict):
                raise fail(name, f"{name} must be a table [{name}], got {_kind(value)}")
            for key, item in value.items():
                if key not in rule:
                    raise fail(f"{name}.{key}", f"unknown key {name}.{key}; keys of [{name}]: "
                                                f"{', '.join(rule)}")  # fmt: skip
                _check_value(f"{name}.{key}", rule[key], item, fail)
        else:
            _check_value(name, rule, value, fail)
    for name, rule in SCHEMA.items():
        if not isinstance(rule, dict):
            if rule.required and name not in data:
                raise fail("", f"missing key {name} ({rule.expected})")
            continue
        if name not in data:
            if name in REQUIRED_TABLES:
                raise fail("", f"missing table [{name}]")
            continue
        for key, item in rule.items():
            if item.required and key not in data[name]:
                raise fail(name, f"missing key {name}.{key} ({item.expected}) in [{name}]")
    robot = data["robot"]
    if ("name" in robot) == ("urdf" in robot):
        raise fail("robot", "give exactly one of robot.name and robot.urdf in [robot]")
    _check_name(data["name"], fail)
    _check_trials(data.get("trials", 1), fail)
    _check_kinds(data, fail)


#: The memory of the smallest trial's record [bytes] (:func:`ilic.learning.record_bytes` of
#: 2 samples, one joint, one axis): a count of trials beyond the memory budget at this size
#: is one no command could run, whatever the trial.
SMALLEST_RECORD = 2 * (8 * (7 + 7) + 1 + 1)


def _check_trials(trials: int, fail) -> None:
    if trials < 1:
        raise fail("trials", f"trials: trials must be an integer >= 1, got {trials}")
    try:
        check.within_budget(trials * SMALLEST_RECORD, f"{trials} trials")
    except BudgetError as e:
        raise fail("trials", f"trials: {e}") from None


def _check_name(name: str, fail) -> None:
    """The experiment's name names its run's folder (``out/NAME``): one path component."""
    from ilic import _validation as check
    from ilic.errors import InputError

    try:
        check.folder_name(name, "name")
    except InputError as error:
        raise fail("name", f"{error} (it names the run's folder out/NAME)") from None


def _check_kinds(data: dict[str, Any], fail) -> None:
    """Refuse a key that the table's kind does not read (:data:`TABLE_KINDS`), or a key
    read only beside another that is absent (:data:`NEEDS`)."""
    for table, (kind_key, default, keys) in TABLE_KINDS.items():
        values = data.get(table, {})
        kind = values.get(kind_key, default)
        for key in values:
            if key not in keys or kind in keys[key]:
                continue
            reads = [k for k, kinds in keys.items() if kind in kinds]
            what = f"{table}.{kind_key} = {kind!r}"
            if table == "law" and kind == "pd":
                raise fail(f"{table}.{key}", f"{table}.{key} is not a setting of kind 'pd': "
                                             f"kind 'pd' (the PD loop alone) learns nothing; "
                                             f"drop {table}.{key}")  # fmt: skip
            readers = ", ".join(repr(k) for k in dict.fromkeys(keys[key]))
            tail = f"{what} reads {', '.join(reads)}" if reads else f"{what} reads none of them"
            raise fail(f"{table}.{key}", f"{table}.{key} is not a setting of {kind_key} {kind!r} "
                                         f"(only of {readers}): {tail}")  # fmt: skip
    for dotted, (needed, off) in NEEDS.items():
        table, _, key = dotted.partition(".")
        other = needed.partition(".")[2]
        if key not in data.get(table, {}):
            continue
        value = data[table].get(other)
        if (off is None and value is None) or (off is not None and value == off and
                                               type(value) is type(off)):  # fmt: skip
            shown = repr(off) if isinstance(off, str) else str(off).lower()
            state = f"{needed} = {shown}" if off is not None else f"no {needed}"
            raise fail(dotted, f"{dotted} is read only with {needed}; with {state} it does "
                               f"nothing: drop it")  # fmt: skip


#: The largest magnitude of a number in an experiment file (:data:`ilic._validation.MAX_MAGNITUDE`).
MAX_MAGNITUDE = check.MAX_MAGNITUDE


def _check_value(key: str, rule: Key, value: Any, fail) -> None:
    if not rule.valid(value):
        raise fail(key, f"{key} must be {rule.expected}, got {_shown(value)}")
    bad = _non_finite(value)
    if bad is not None:
        raise fail(key, f"{key} must be finite, got {bad}")
    huge = _huge(value)
    if huge is not None:
        raise fail(key, f"{key}: {huge:g} is beyond ±{MAX_MAGNITUDE:g}, where the trial's "
                        "arithmetic overflows")  # fmt: skip


def _huge(value: Any) -> float | None:
    """The first float of a value (a number, or lists or tables of them) whose magnitude
    is beyond :data:`MAX_MAGNITUDE`, or None (integers are counts, checked on their own)."""
    if isinstance(value, float):
        return value if abs(value) > MAX_MAGNITUDE else None
    if isinstance(value, dict):
        value = list(value.values())
    if isinstance(value, list):
        for item in value:
            huge = _huge(item)
            if huge is not None:
                return huge
    return None


def _non_finite(value: Any) -> float | None:
    """The first nan or inf in a value (a number, or lists of them), or None."""
    if isinstance(value, float):
        return None if np.isfinite(value) else value
    if isinstance(value, list):
        for item in value:
            bad = _non_finite(item)
            if bad is not None:
                return bad
    if isinstance(value, dict):
        return _non_finite(list(value.values()))
    return None


def _kind(value: Any) -> str:
    return {dict: "a table", list: "a list", str: "a string", bool: "a boolean"}.get(
        type(value), type(value).__name__
    )


def _shown(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


# ----------------------------------------------------------------------------- building


def load_experiment(path: str | os.PathLike, **values: Any):
    """Read an experiment file and build it (:func:`build_experiment`); ``values`` replace
    keys given as ``table__key`` (e.g. ``trial__sampling_rate=250``)."""
    spec = read_experiment_file(path)
    if values:
        spec = spec.with_values({k.replace("__", "."): v for k, v in values.items()})
    return build_experiment(spec)


def build_experiment(spec: ExperimentSpec):
    """The :class:`Experiment` an experiment file describes (its trials in ``trials``)."""
    from ilic.experiments.experiment import Experiment

    robot = _build("robot", spec, _robot)
    kind = spec.get("task", "kind")
    if kind == "joint":
        experiment = _joint_experiment(spec, robot)
    else:
        experiment = _frame_experiment(spec, robot)
    notes = spec.data.get("notes") or experiment.notes
    experiment = _build("trials", spec, lambda s: Experiment(
        spec.data["name"], experiment.setup, experiment.law, notes,
        trials=int(spec.data.get("trials", 25)), spec=spec.data,
    ))  # fmt: skip
    _check_integrable(spec, experiment.setup)
    if "plant" in spec.data:
        sensing = experiment.setup.sensing
        experiment = _build("plant", spec, _plant, experiment)
        if "sensing" in spec.data:  # the file's own sensors over the scenario's
            experiment = replace(experiment, setup=replace(experiment.setup, sensing=sensing))
    if "lead" in spec.data["law"] and hasattr(experiment.law, "delay_samples"):
        lead = int(spec.data["law"]["lead"])
        samples = experiment.setup.settings.samples
        if not 0 <= lead < samples:
            raise spec.error("law.lead", f"law.lead must be a whole number of samples >= 0 and "
                                         f"shorter than the trial ({samples} samples), got "
                                         f"{lead}")  # fmt: skip
        experiment = _build("law", spec, lambda s: replace(
            experiment, law=replace(experiment.law, delay_samples=lead)))  # fmt: skip
    if "limits" in spec.data:
        experiment = _build("limits", spec, _limits, experiment)
    if "learner" in spec.data:
        measurement = _build("learner", spec, _measurement, experiment.setup.task.dim,
                             experiment.setup.settings.samples)  # fmt: skip
        identification = _build("learner", spec, _identification, experiment.setup)
        safeguard = _build("learner", spec, _safeguard)
        experiment = replace(experiment, measurement=measurement, identification=identification,
                             safeguard=safeguard)  # fmt: skip
    return experiment


#: The fastest mode of the target impedance, alone or against the surface, that the ideal
#: response (eqs. 21–22) can be integrated over: this many radians per second per hertz of
#: the sampling rate (the integrator's budget:
#: :data:`ilic.sim.ideal_response.EVALUATIONS_PER_SAMPLE`).
FASTEST_MODE_PER_HZ = 1000.0


def _check_integrable(spec: ExperimentSpec, setup) -> None:
    """Refuse a target impedance, or a surface against it, so stiff (or, the target, so
    damped) that its fastest mode is beyond :data:`FASTEST_MODE_PER_HZ` × the sampling rate:
    the ideal response could not be integrated over the trial, and no controller at this
    rate tracks it. The message names the key."""
    from ilic.environments.compliant_surface import CompliantSurface

    impedance, rate = setup.impedance, setup.settings.sampling_rate
    reach = FASTEST_MODE_PER_HZ * rate
    with np.errstate(all="ignore"):
        inverse = np.linalg.inv(impedance.inertia)
        spring = float(np.sqrt(np.abs(np.linalg.eigvals(inverse @ impedance.stiffness)).max()))
        damper = float(np.abs(np.linalg.eigvals(inverse @ impedance.damping)).max())
        lightest = float(np.abs(np.linalg.eigvals(inverse)).max())
    table = spec.data.get("target", {})
    for mode, name, key in ((spring, "stiffness", "stiffness"), (damper, "damping", "damping")):
        if not (np.isfinite(mode) and mode <= reach):
            given = f"target.{key}" if key in table else "target"
            raise spec.error(given, f"the target's {name} makes a mode of {mode:.3g} rad/s, "
                             f"beyond {reach:.3g} rad/s ({FASTEST_MODE_PER_HZ:g} x the "
                             f"{rate:g} Hz sampling rate): its ideal response cannot be "
                             "integrated")  # fmt: skip
    environment = setup.environment
    if isinstance(environment, CompliantSurface):
        with np.errstate(all="ignore"):
            mode = float(np.sqrt(abs(environment.stiffness) * lightest))
        if not (np.isfinite(mode) and mode <= reach):
            raise spec.error("environment.stiffness", f"the surface's stiffness against the "
                             f"target inertia makes a mode of {mode:.3g} rad/s, beyond "
                             f"{reach:.3g} rad/s ({FASTEST_MODE_PER_HZ:g} x the {rate:g} Hz "
                             "sampling rate): its ideal response cannot be integrated")  # fmt: skip


def _build(table: str, spec: ExperimentSpec, build: Callable, *args: Any) -> Any:
    """Run a builder; an ilic error becomes one that names the table and its line."""
    try:
        return build(spec, *args)
    except ExperimentFileError:
        raise
    except IlicError as e:
        raise spec.error(table, str(e)) from e


def _plant(spec: ExperimentSpec, experiment):
    """The experiment on the ``[plant]`` table's scenario, varied by the table's other keys
    (:class:`ilic.experiments.scenarios.PlantChanges`)."""
    from ilic.experiments.scenarios import PlantChanges, scenario, varied_scenario

    table = dict(spec.data["plant"])
    name = table.pop("scenario", "ideal")
    changes = PlantChanges(**table) if table else None
    if "damping" in spec.data.get("environment", {}) and table.get("engine") != "mujoco":
        contact = scenario(name, experiment.setup.robot.name).contact
        if contact.get("hunt_crossley"):
            raise spec.error(
                "environment.damping",
                f"the {name!r} scenario's Hunt-Crossley contact sets the damping from the "
                "plane's stiffness (c = 1.5 alpha k): set plant.hunt_crossley_alpha [s/m] "
                "instead",
            )
    return varied_scenario(experiment, name, changes)  # MuJoCo's refusals name [plant] too


def _robot(spec: ExperimentSpec):
    from ilic.robot import load_robot

    robot = spec.data["robot"]
    lock = robot.get("lock", [])
    return load_robot(
        robot.get("name") or robot["urdf"],
        locked_joints=lock,
        package_dirs=robot.get("package_dirs", ()),
        armature=robot.get("armature"),
    )


def _settings(spec: ExperimentSpec, duration: float, samples: int | None = None):
    from ilic.sim.setup import TrialSettings, samples_within

    fs = float(spec.get("trial", "sampling_rate"))
    if samples is None:
        samples_within(duration, fs)  # a duration no memory holds is refused, not overflowed
        samples = int(round(duration * fs)) + 1
    default = samples
    return TrialSettings(fs, int(spec.get("trial", "samples", default)),
                         substeps=int(spec.get("trial", "substeps", 2)))  # fmt: skip


def _target(spec: ExperimentSpec, dim: int):
    from ilic.impedance import TargetImpedance

    target = spec.data["target"]
    inertia = _square(spec, "target.inertia", target["inertia"], dim)
    given = [k for k in ("damping", "stiffness") if k in target]
    ratios = [k for k in ("natural_frequency", "damping_ratio") if k in target]
    if given and ratios:
        raise spec.error("target", "give damping and stiffness, or natural_frequency and "
                                   "damping_ratio, not both")  # fmt: skip
    if len(given) == 2:
        return TargetImpedance(
            inertia,
            _square(spec, "target.damping", target["damping"], dim),
            _square(spec, "target.stiffness", target["stiffness"], dim),
        )
    if len(ratios) == 2:
        omega, zeta = float(target["natural_frequency"]), float(target["damping_ratio"])
        with np.errstate(over="ignore", invalid="ignore"):  # refused by TargetImpedance
            damping, stiffness = 2 * zeta * omega * inertia, np.float64(omega) ** 2 * inertia
        return TargetImpedance(inertia, damping, stiffness)
    raise spec.error(
        "target",
        "give target.damping and target.stiffness, or target.natural_frequency [rad/s] and "
        "target.damping_ratio",
    )


def _square(spec: ExperimentSpec, key: str, value: Any, size: int) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    if array.ndim == 0:
        return float(array) * np.eye(size)
    if array.ndim == 1:
        if array.shape != (size,):
            raise spec.error(key, f"expected {size} diagonal values, got {array.size}")
        return np.diag(array)
    if array.shape != (size, size):
        raise spec.error(key, f"expected a {size}x{size} matrix, got {array.shape[0]}x"
                              f"{array.shape[1]}")  # fmt: skip
    return array


def _rectangular(spec: ExperimentSpec, key: str, value: Any, n: int, m: int) -> np.ndarray:
    if n == m:
        return _square(spec, key, value, n)
    array = np.asarray(value, dtype=float)
    if array.shape != (n, m):
        raise spec.error(key, f"expected a {n}x{m} matrix (rows of {m}), got shape "
                              f"{array.shape}")  # fmt: skip
    return array


def _q_filter(spec: ExperimentSpec, n: int):
    from ilic.laws.q_filter import QFilter

    law = spec.data["law"]
    if "q_cutoff" not in law:
        return None
    value = law["q_cutoff"]
    order = int(law.get("q_order", 4))
    if isinstance(value, list):
        cutoffs = tuple(None if c == "none" else float(c) for c in value)
        if len(cutoffs) != n:
            raise spec.error("law.q_cutoff", f"expected {n} cutoffs (one per joint), got "
                                             f"{len(cutoffs)}")  # fmt: skip
        return QFilter(cutoffs, order=order)
    return QFilter(float(value), order=order)


def _sensing(spec: ExperimentSpec, n: int, m: int):
    from ilic.sim.sensing import EncoderQuantizer, ForceSensorNoise, Sensing

    table = spec.data.get("sensing")
    if not table:
        return None
    encoders = None
    if "encoder_resolution" in table:
        resolution = table["encoder_resolution"]
        if len(resolution) != n:
            raise spec.error(
                "sensing.encoder_resolution",
                f"expected {n} values (one per joint), got {len(resolution)}",
            )
        if min(resolution) < 0:
            raise spec.error("sensing.encoder_resolution", f"must be >= 0 (0: exact), got "
                                                           f"{min(resolution):g}")  # fmt: skip
        encoders = EncoderQuantizer(np.array([r if r > 0 else np.inf for r in resolution]))
    noise = None
    if "force_noise" in table or "force_bias" in table:
        std = table.get("force_noise", [0.0] * m)
        bias = table.get("force_bias", [0.0] * len(std))
        for key, values in (("force_noise", std), ("force_bias", bias)):
            if len(values) != m:
                raise spec.error(f"sensing.{key}", f"expected {m} values (one per task axis), "
                                                   f"got {len(values)}")  # fmt: skip
        noise = ForceSensorNoise(std, bias)
    cutoff = table.get("velocity_cutoff")
    nyquist = float(spec.get("trial", "sampling_rate")) / 2
    if cutoff is not None and cutoff > nyquist:
        raise spec.error(
            "sensing.velocity_cutoff",
            f"must not exceed the Nyquist frequency {nyquist:g} Hz (f_s / 2), got {cutoff:g}",
        )
    if int(table.get("seed", 0)) < 0:
        raise spec.error("sensing.seed", f"must be an integer >= 0, got {table['seed']}")
    return Sensing(
        encoders, noise, velocity_cutoff_hz=table.get("velocity_cutoff"),
        seed=int(table.get("seed", 0)),
    )  # fmt: skip


def _measurement(spec: ExperimentSpec, m: int, samples: int | None = None):
    """How the learner estimates a trial from its log (the ``[learner]`` table): the
    off-line derivatives and the force above which a sample is contact."""
    from ilic.laws.measurement import Measurement

    table = spec.data["learner"]
    differentiation = table.get("differentiation", "fft")
    cutoff = table.get("derivative_cutoff")
    if isinstance(cutoff, list):
        if len(cutoff) != m:
            raise spec.error(
                "learner.derivative_cutoff",
                f"expected {m} cutoffs (one per task axis), got {len(cutoff)}",
            )
        cutoff = tuple(float(c) for c in cutoff)
    if differentiation == "fft" and cutoff is None:
        fs = float(spec.get("trial", "sampling_rate"))
        cutoff = fs / 2
    measurement = Measurement(
        cutoff, differentiation, float(table.get("contact_threshold", 0.0)),
        filter_force=bool(table.get("filter_force", False)),
        end_window=_per_task_axis(spec, "learner.end_window", table.get("end_window", 1.5), m),
        end_degree=_per_task_axis(spec, "learner.end_degree", table.get("end_degree", 4), m),
    )  # fmt: skip
    if samples is not None:
        try:
            measurement.check_grid(m, samples, float(spec.get("trial", "sampling_rate")))
        except IlicError as error:
            raise spec.error("learner.derivative_cutoff", str(error)) from None
    return measurement


def _per_task_axis(spec: ExperimentSpec, key: str, value: Any, m: int) -> Any:
    """One value, or a tuple of one per task axis (checked to have m)."""
    if not isinstance(value, list):
        return value
    if len(value) != m:
        raise spec.error(key, f"expected {m} values (one per task axis), got {len(value)}")
    return tuple(value)


def _limits(spec: ExperimentSpec, experiment):
    """What the arm tolerates (the ``[limits]`` table; docs/limits.md), checked on its robot
    and against the ideal response's peak force (a force limit below F_e is refused before
    learning)."""
    from ilic.errors import InputError
    from ilic.limits import Limits

    table = spec.data["limits"]
    limits = Limits(**{key: (value if not isinstance(value, list) else np.asarray(value))
                       for key, value in table.items()})  # fmt: skip
    limits.resolve(experiment.setup.robot)
    if limits.contact_force is not None:
        peak = float(experiment.setup.task.force_magnitude(experiment.ideal().force).max())
        try:
            limits.check_target_force(peak)
        except InputError as error:
            raise spec.error("limits.contact_force", str(error)) from None
    return replace(experiment, limits=limits)


def _identification(spec: ExperimentSpec, setup):
    """How the learner identifies the surface (the ``[learner]`` table's ``contact_stiffness``
    and ``contact_normal``; :mod:`ilic.laws.surface_identification`)."""
    from ilic.environments.compliant_surface import CompliantSurface
    from ilic.laws.surface_identification import SurfaceIdentification

    table = spec.data["learner"]
    normal = table.get("contact_normal")
    if isinstance(normal, str):  # "surface": the experiment's own surface's normal
        if not isinstance(setup.environment, CompliantSurface):
            raise spec.error("learner.contact_normal", "'surface' needs an [environment] plane")
        normal = setup.environment.normal
    elif normal is not None:
        normal = np.asarray(normal, dtype=float)
    identification = SurfaceIdentification.from_option(table.get("contact_stiffness"), normal)
    identification.check_task(setup.task)
    return identification


def _safeguard(spec: ExperimentSpec):
    """How the learner watches itself (the ``[learner]`` table's ``safeguard`` keys;
    :mod:`ilic.laws.safeguard`)."""
    from ilic.laws.safeguard import Safeguard

    table = spec.data["learner"]
    values = {key: table[f"safeguard_{key}"] for key in ("growth", "patience", "reduction",
              "floor", "start") if f"safeguard_{key}" in table}  # fmt: skip
    return Safeguard(**values, enabled=bool(table.get("safeguard", True)))


def _plane(spec: ExperimentSpec, axis_names: tuple[str, ...]):
    from ilic.environments.compliant_surface import CompliantSurface

    table = spec.data.get("environment", {"kind": "none"})
    if table["kind"] == "none":
        return None
    for key in ("offset", "stiffness"):
        if key not in table:
            raise spec.error("environment", f"missing key environment.{key} of the plane")
    if ("axis" in table) == ("normal" in table):
        raise spec.error("environment", "give exactly one of environment.axis and "
                                        "environment.normal for the plane")  # fmt: skip
    offset = float(table["offset"])
    if "axis" in table:
        axis = table["axis"]
        sign = -1.0 if axis.startswith("-") else 1.0
        name = axis.lstrip("+-")
        if name not in axis_names:
            raise spec.error("environment.axis", f"unknown axis {name!r}; axes: "
                                                 f"{', '.join(axis_names)}")  # fmt: skip
        normal = np.zeros(len(axis_names))
        normal[axis_names.index(name)] = sign
        offset *= sign
    else:
        normal = np.asarray(table["normal"], dtype=float)
        if normal.shape != (len(axis_names),):
            raise spec.error(
                "environment.normal",
                f"expected {len(axis_names)} values ({', '.join(axis_names)}), got {normal.size}",
            )
    damping, mass = float(table.get("damping", 0.0)), float(table.get("mass", 0.0))
    return CompliantSurface(normal, offset, float(table["stiffness"]), damping, mass)


def _joint_experiment(spec: ExperimentSpec, robot):
    from dataclasses import replace

    from ilic.analysis.design import gravity_gains, matched_pd_gains
    from ilic.experiments.experiment import Experiment
    from ilic.io.text import load_trajectory
    from ilic.reference import paper_reference
    from ilic.sim.setup import FeedbackGains, Setup, check_trial_size, samples_within
    from ilic.tasks.joint_space import JointSpace

    task = JointSpace(robot)
    n = robot.nv
    reference_kind = spec.get("reference", "kind")
    fs = float(spec.get("trial", "sampling_rate"))
    samples = None
    if reference_kind == "paper":
        if n != 3:
            raise spec.error("reference.kind", f"'paper' is eq. 61 of the TT3000's 3 joints; "
                                               f"robot {robot.name!r} has {n}")  # fmt: skip
        reference = _build("trial", spec, lambda s: paper_reference(fs))
        samples = 3600  # T = 3600 / f_s (Section 5.2)
        duration = samples / fs
    elif reference_kind == "waypoints":
        reference = _build("reference", spec, _waypoints, n)
        waypoints = np.array(spec.get("reference", "waypoints"), dtype=float)
        _within_joint_ranges(spec, "reference.waypoints", robot, waypoints[:, 1:])
        duration = reference.duration
    else:
        reference = _build("reference", spec, lambda s: load_trajectory(
            _required_key(s, "reference", "file"), robot.joint_names,
            (robot.lower_limits, robot.upper_limits)))  # fmt: skip
        duration = reference.duration
        samples = _build("trial", spec, lambda s: samples_within(duration, fs))
    settings = _build("trial", spec, _settings, duration, samples)
    _build("trial", spec, lambda s: check_trial_size(settings.samples, n, task.dim))
    target = _build("target", spec, _target, task.dim)
    environment = _build("environment", spec, _plane, task.axis_names)
    sensing = _build("sensing", spec, _sensing, n, task.dim)
    gains_table = spec.data["gains"]
    placeholder = FeedbackGains(np.eye(n), np.eye(n))

    def setup_with(gains):
        return Setup(robot, task, target, gains, reference, settings, environment,
                     sensing=sensing)  # fmt: skip

    setup = _build("gains", spec, lambda s: setup_with(placeholder))
    design = gains_table["design"]
    if design == "given":
        gains = _build("gains", spec, _given_gains, n)
    else:
        at = float(gains_table.get("at", 0.5 * settings.duration))
        q_bar = reference.evaluate([at])[0][0]
        gains = _build("gains", spec, lambda s: matched_pd_gains(setup, q_bar))
        if design == "gravity":
            gains = _build("gains", spec, lambda s: gravity_gains(
                setup, gains_table.get("max_sag", 0.01), gains))  # fmt: skip
    setup = replace(setup, gains=gains)
    law = _build("law", spec, _joint_law, setup)
    return Experiment(spec.data["name"], setup, law, _notes(spec, setup))


def _required_key(spec: ExperimentSpec, table: str, key: str) -> Any:
    value = spec.get(table, key)
    if value is None:
        raise spec.error(table, f"missing key {table}.{key}")
    return value


def _waypoints(spec: ExperimentSpec, dim: int):
    from ilic.experiments.contact import waypoint_path

    rows = np.array(_required_key(spec, "reference", "waypoints"), dtype=float)
    if rows.shape[1] != dim + 1:
        raise spec.error("reference.waypoints", f"rows must be [t, {dim} values], got "
                                                f"{rows.shape[1]} numbers per row")  # fmt: skip
    scale = float(spec.get("reference", "time_scale", 1.0))
    if not scale > 0:
        raise spec.error("reference.time_scale", f"must be > 0, got {scale:g}")
    rows[:, 0] *= scale
    duration = spec.get("reference", "duration")
    return waypoint_path(rows, None if duration is None else scale * float(duration))


def _within_joint_ranges(spec: ExperimentSpec, key: str, robot, q: np.ndarray) -> None:
    """Refuse joint values (rows of waypoints, a start) more than a joint's range beyond its
    URDF limits, as a CSV reference is refused."""
    far = robot.far_outside_range(np.atleast_2d(q))
    if far is not None:
        i, j = far
        joint = robot.joint_names[j]
        lower, upper = robot.lower_limits[j], robot.upper_limits[j]
        row = f"row {i + 1}: " if np.ndim(q) == 2 else ""
        raise spec.error(key, f"{row}{joint} = {np.atleast_2d(q)[i, j]:.6g} is far outside "
                              f"{joint}'s range [{lower:.6g}, {upper:.6g}] (the URDF's "
                              f"limits)")  # fmt: skip


def _given_gains(spec: ExperimentSpec, n: int):
    from ilic.sim.setup import FeedbackGains

    table = spec.data["gains"]
    for key in ("kp", "kv"):
        if key not in table:
            raise spec.error("gains", f"design 'given' needs gains.{key}")
    return FeedbackGains(_square(spec, "gains.kp", table["kp"], n),
                         _square(spec, "gains.kv", table["kv"], n))  # fmt: skip


def _joint_law(spec: ExperimentSpec, setup):
    """The [law] table's law on a setup (every kind of :data:`LAW_KINDS`)."""
    from ilic.laws.eq16 import LearningLaw, ModelBasedGain
    from ilic.laws.norm_optimal import REGULARIZATION, NormOptimalLaw
    from ilic.laws.pd_only import PDOnlyLaw
    from ilic.laws.plant_inversion import PlantInversionLaw
    from ilic.laws.tracking import TrackingLaw

    law = spec.data["law"]
    n, m = setup.robot.nv, setup.task.dim
    kind = law["kind"]
    for key in KIND_KEYS:
        if key in law and kind not in KIND_KEYS[key]:
            raise spec.error(f"law.{key}", f"law.{key} is not a setting of kind {kind!r}")
    if kind == "pd":
        if "q_cutoff" in law or "gamma" in law:
            raise spec.error("law", "kind 'pd' (the PD loop alone) learns nothing: drop its "
                                    "gamma and q_cutoff")  # fmt: skip
        return PDOnlyLaw()
    q_filter = _q_filter(spec, n)
    if q_filter is not None:
        settings = setup.settings
        try:
            q_filter.check_grid(n, settings.samples, settings.sampling_rate, "law.q_cutoff")
        except IlicError as error:
            raise spec.error("law.q_cutoff", str(error)) from None
    if kind == "constant":
        if "L" not in law:
            raise spec.error("law", "kind 'constant' needs law.L")
        return LearningLaw(_rectangular(spec, "law.L", law["L"], n, m), q_filter)
    if kind == "tracking":
        return TrackingLaw.for_setup(setup, float(law.get("gamma", 1.0)), q_filter=q_filter)
    if kind == "norm_optimal":
        built = NormOptimalLaw.for_setup(
            setup, float(law.get("regularization", REGULARIZATION)),
            null_space_weight=float(law.get("null_space_weight", 1.0)),
            error_weight=None if "error_weight" not in law else _square(
                spec, "law.error_weight", law["error_weight"], m),
            size_weight=0.0 if "size_weight" not in law else _square(
                spec, "law.size_weight", law["size_weight"], n),
            q_filter=q_filter,
        )  # fmt: skip
        if "change_weight" in law:
            from dataclasses import replace

            built = replace(built, change_weight=_square(spec, "law.change_weight",
                                                         law["change_weight"], n))  # fmt: skip
        return built
    gamma = float(law.get("gamma", 0.5))
    if kind == "model_based":
        return LearningLaw(ModelBasedGain.for_setup(setup, gamma), q_filter)
    return PlantInversionLaw.for_setup(setup, gamma, q_filter=q_filter)


def _frame_experiment(spec: ExperimentSpec, robot):
    from ilic.experiments.contact import contact_task

    task = spec.data["task"]
    if "frame" not in task:
        raise spec.error("task", f"a {task['kind']} task needs task.frame")
    axes = ("x", "y", "z")
    if spec.get("reference", "kind") != "waypoints":
        raise spec.error("reference.kind", "a frame task's reference is 'waypoints' of the "
                                           "frame's translation [t, x, y, z]")  # fmt: skip
    path = _build("reference", spec, _waypoints, 3)
    start = task.get("start")
    if isinstance(start, list):
        if len(start) != robot.nv:
            raise spec.error("task.start", f"expected {robot.nv} joint values "
                                           f"({', '.join(robot.joint_names)}), got "
                                           f"{len(start)}")  # fmt: skip
        _within_joint_ranges(spec, "task.start", robot, np.array(start, dtype=float))
    surface = _build("environment", spec, _plane, axes)
    dim = 3 if task["kind"] == "position" else 6
    target = _build("target", spec, _target, dim)
    n = robot.nv
    gains_table = spec.data["gains"]
    gains = gains_table["design"]
    if gains == "given":
        gains = _build("gains", spec, _given_gains, n)
    law_table = spec.data["law"]
    q_filter = _build("law", spec, _q_filter, n)

    def law(setup):  # the [law] table's law on the contact task's setup
        return _build("law", spec, _joint_law, setup)

    fs = float(spec.get("trial", "sampling_rate"))
    sensing = _build("sensing", spec, _sensing, n, dim)

    def build(s: ExperimentSpec):
        return contact_task(
            robot, task["frame"], surface, path,
            start=task.get("start"), orientation="hold" if task["kind"] == "pose" else "free",
            posture=task.get("posture", True), target=target, gains=gains,
            gains_at=gains_table.get("at"), max_sag=gains_table.get("max_sag", 0.01),
            law=law, rate=float(law_table.get("gamma", 0.5)), q_filter=q_filter,
            sampling_rate=fs, substeps=int(spec.get("trial", "substeps", 2)), sensing=sensing,
            name=spec.data["name"],
        )  # fmt: skip

    return _build("task", spec, build)


def _notes(spec: ExperimentSpec, setup) -> str:
    return (
        f"{setup.robot.name}, X = {setup.task.label}, f_s = {setup.settings.sampling_rate:g} Hz, "
        f"{setup.settings.samples} samples (from {spec.source})"
    )
