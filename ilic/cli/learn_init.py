"""Create a learner state for logged trials (see learn-step).

Usage: ``ilic learn-init --from EXPERIMENT --out LEARNER.npz`` (or the setup's options
instead of ``--from``). The state holds the robot, task, target impedance, reference and law,
and how the learner reads a log: the off-line derivatives (``--differentiation``, ``--cutoff``
per task axis, ``--end-window``, ``--end-degree``), the force above which a sample is contact
(``--contact-threshold``), the control delay the law leads by (``--delay``), how it identifies
the surface (``--contact-stiffness``, ``--contact-normal``; ``--environment`` is the prior) and
how it watches itself (``--no-safeguard``), and the limits it keeps (``--effort-limit``,
``--effort-margin``, ``--torque-rate``, ``--max-force``, ``--joint-margin``, ``--max-step``,
``--limits-mode``; docs/limits.md). With ``--from`` every one of these is the experiment's,
exactly as ``ilic run`` uses it; an option given beside ``--from`` overrides the file's value
and says so. ``--feedforward-out`` is written before the state: a run killed before it ended
leaves no new state and can be run again as it was.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from ilic.cli.common import (
    EXIT_OK,
    BadInput,
    add_gain_options,
    check_outputs,
    command_parser,
    gain_inputs,
    gain_setup,
    parse_cutoffs,
    parse_gain,
    source_experiment,
)
from ilic.errors import InputError

NAME = "learn-init"
#: Laws chosen by name with ``--law`` (the others by their own options).
NAMED_LAWS = ("norm_optimal", "tracking", "pd")
#: Without ``--from``: the measurement's defaults.
DEFAULT_CUTOFF = "5"
DEFAULT_CONTACT_THRESHOLD = 1.0


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``ilic learn-init``."""
    parser = command_parser(subparsers, NAME, __doc__)
    add_gain_options(parser)
    parser.add_argument("--L", help="constant learning gain L (n×m)")
    parser.add_argument("--gamma", type=float, help="model-based L(q) = γ R J⁺ (M_m + M_E)⁻¹ "
                        "(with --law tracking: the share of K_p, K_v it learns with)")  # fmt: skip
    parser.add_argument("--inversion", type=float, metavar="GAMMA",
                        help="plant-inversion law at rate γ (ilic.laws.plant_inversion); needs the "
                             "rig's --Kp and --Kv")  # fmt: skip
    parser.add_argument("--law", choices=NAMED_LAWS, default=None,
                        help="norm-optimal ILC, trajectory-tracking ILC or the PD loop alone, on "
                        "the setup's gains (--Kp, --Kv or --from)")  # fmt: skip
    parser.add_argument("--contact-threshold", type=float, default=None,
                        help="|F| above it is contact [N] (default: the file's; else "
                        f"{DEFAULT_CONTACT_THRESHOLD:g})")  # fmt: skip
    parser.add_argument("--filter-force", action=argparse.BooleanOptionalAction, default=None,
                        help="low-pass the logged force like the positions (with fft): the "
                        "sensor's broadband noise stays out of ŵ (default: the file's; else "
                        "off)")  # fmt: skip
    parser.add_argument("--differentiation", choices=["fft", "central"], default=None,
                        help="off-line Ẋ, Ẍ: the FFT filter or central differences (default: "
                        "the file's; else fft)")  # fmt: skip
    parser.add_argument("--cutoff", default=None,
                        help="FFT cutoff [Hz], one or one per task axis (40,2,2) (default: the "
                        f"file's; else {DEFAULT_CUTOFF})")  # fmt: skip
    parser.add_argument("--end-window", default=None,
                        help="the FFT filter's end fits, in periods of the cutoff, one or one "
                        "per task axis (default: the file's; else 1.5)")  # fmt: skip
    parser.add_argument("--end-degree", default=None,
                        help="the FFT filter's end fits' degree (2-6), one or one per task axis "
                        "(default: the file's; else 4)")  # fmt: skip
    parser.add_argument("--delay", type=int, default=None,
                        help="the rig's control delay [samples]: the law leads by it (default: "
                        "the file's; else 0)")  # fmt: skip
    parser.add_argument("--q-cutoff", default=None, help="Q-filter cutoff [Hz], or one per joint")
    parser.add_argument("--q-order", type=int, default=None,
                        help="Q-filter order (with --q-cutoff; default 4)")  # fmt: skip
    parser.add_argument("--contact-stiffness", default=None, metavar="K|estimate|none",
                        help="the surface's stiffness [N/m] fixed, identified from each log "
                        "('estimate'), or no surface in the law ('none') (default: the file's; "
                        "else estimate)")  # fmt: skip
    parser.add_argument("--contact-normal", default=None, metavar="N1,N2,...|surface",
                        help="the surface's normal in task coordinates, or 'surface' (the "
                        "--environment's or the file's plane) (default: the file's; else "
                        "estimated from the force on the translational axes)")  # fmt: skip
    parser.add_argument("--safeguard", action=argparse.BooleanOptionalAction, default=None,
                        help="watch learning and return to the best trial when it grows "
                        "(ilic.laws.safeguard) (default: the file's; else on)")  # fmt: skip
    parser.add_argument("--out", required=True, help="learner state file (.npz), new")
    group = parser.add_argument_group("limits the learner keeps (docs/limits.md)")
    group.add_argument("--effort-limit", default=None, metavar="urdf|U|U1,U2,...",
                       help="|u| per joint [N m or N]: the URDF's, one value, or one per joint")
    group.add_argument("--effort-margin", type=float, default=None,
                       help="share of --effort-limit kept, in (0, 1] (default 1)")
    group.add_argument("--torque-rate", default=None, metavar="R|R1,R2,...",
                       help="|du/dt| per joint [N m/s or N/s] (a Franka: 1000)")
    group.add_argument("--max-force", type=float, default=None,
                       help="|F| on the task's translational axes [N] (a reflex threshold)")
    group.add_argument("--joint-margin", default=None, metavar="D|D1,D2,...",
                       help="distance kept from the URDF's position limits [rad or m]")
    group.add_argument("--max-step", default=None, metavar="S|S1,S2,...",
                       help="|m_{k+1} - m_k| per sample and joint [N m or N]")
    group.add_argument("--limits-mode", choices=("keep", "check"), default=None,
                       help="keep: change the law's update to keep the limits (default); "
                            "check: refuse an update whose predicted trial crosses one")
    parser.add_argument("--feedforward-out", default=None, metavar="M0.csv",
                        help="write m_0, the first trial's feedforward (kept within the "
                        "limits), for the rig")  # fmt: skip
    parser.add_argument("--gravity-compensated", action="store_true",
                        help="the rig's controller adds g(q) itself (a Franka): its logs' m is "
                        "read with g(q) added, and learn-step writes m - g(q_d)")  # fmt: skip
    parser.add_argument("--force", action="store_true", help="replace an existing --out")
    return parser


def run(args: argparse.Namespace) -> int:
    """Run ``ilic learn-init`` with parsed arguments."""
    from ilic.io.logs import log_columns
    from ilic.learner import LearnerState

    outputs = {"--out": args.out}
    if args.feedforward_out is not None:
        outputs["--feedforward-out"] = args.feedforward_out
    check_outputs(gain_inputs(args), outputs)
    if Path(args.out).exists() and not args.force:
        raise BadInput(
            f"{args.out} exists: a learner state holds every trial learned so far; "
            "remove it or pass --force to start afresh"
        )
    experiment = source_experiment(args)
    setup, paper_gain = (experiment.setup, None) if experiment else gain_setup(args)
    notes: list[str] = []
    spec = law_options(args, experiment, setup, paper_gain, notes)
    measurement = measurement_options(args, experiment, setup, notes)
    identification = identification_options(args, experiment, setup, notes)
    safeguard = safeguard_options(args, experiment, notes)
    limits = limits_options(args, experiment, setup, notes)
    try:
        state = LearnerState.from_setup(setup, spec, measurement, identification, safeguard,
                                        limits, args.gravity_compensated)  # fmt: skip
    except InputError as error:  # the measurement's grid check: say it was --cutoff
        if str(error).startswith("cutoff_hz"):
            raise BadInput(f"--cutoff: {error}") from error
        raise
    first = None
    if state.learner.keeps_limits:  # m_0 within the limits, on the model's first trial
        state.feedforward, first = state.learner.first_feedforward()
    if Path(args.out).exists():  # --force: not while a learn-step holds the state
        from ilic.io.files import exclusive_lock

        with exclusive_lock(args.out, "learner state"):
            path = save_state(state, args.out, args.feedforward_out)
    else:
        path = save_state(state, args.out, args.feedforward_out)
    for note in notes:
        print(f"note: {note}")
    described = state.learner.identification
    surface = "estimated" if described.mode == "estimate" else "none"
    if described.mode == "fixed":
        surface = f"{described.stiffness:g} N/m fixed"
    print(f"wrote {path}: {setup.settings.samples} samples at {setup.settings.sampling_rate:g} Hz; "
          f"law {spec['kind']}, lead {spec.get('delay_samples', 0)} samples; surface stiffness "
          f"{surface}; safeguard {'on' if safeguard.enabled else 'off'}")  # fmt: skip
    if limits is not None and limits.active:
        print(f"limits ({limits.mode}): {describe_limits(limits.resolve(setup.robot))}")
    if args.gravity_compensated:
        print("gravity: the rig adds g(q); logs are read with g(q) added, m - g(q_d) is written")
    if first is not None:
        peaks = first.predicted.peaks()
        print(f"m_0 kept within the limits on the model's first trial: peak |du/dt| "
              f"{max(peaks['rate']):.4g}, |F| {peaks['force']:.4g} N; largest |m_0| "
              f"{float(np.abs(state.feedforward).max()):.4g}")  # fmt: skip
    if args.feedforward_out is not None:
        print(f"wrote {args.feedforward_out}: m_0, the first trial's feedforward")
    elif first is not None and np.any(state.feedforward):
        print("note: m_0 is not zero (the limits shaped it): write it with --feedforward-out "
              "and run the first trial with it")  # fmt: skip
    columns = log_columns(setup.robot.joint_names, setup.task.axis_names)
    print(f"log columns: {','.join(columns)} (optionally u_<joint>...)")
    return EXIT_OK


def save_state(state: Any, out: str, feedforward_out: str | None) -> Path:
    """Write m_0 to ``feedforward_out`` (if given), then the state to ``out``: the state is
    written last, so a run killed before it finished has left no new state, and running it
    again writes both (a state at ``out`` without its m_0 file is never left behind)."""
    if feedforward_out is not None:
        from ilic.io.logs import write_feedforward

        rig = state.rig_feedforward(state.feedforward)
        write_feedforward(feedforward_out, state.time, rig, state.robot.joint_names)
    return state.save(out)


def law_options(
    args: argparse.Namespace, experiment: Any, setup: Any, paper_gain: Any, notes: list[str]
) -> dict[str, Any]:
    """The law's specification (:mod:`ilic.laws.specs`): the experiment's, or the one the law
    options give; with its lead and Q-filter."""
    from ilic.laws.specs import law_spec

    chosen = [
        name for name in ("L", "gamma", "inversion", "law") if getattr(args, name) is not None
    ]
    if args.law == "tracking" and chosen == ["gamma", "law"]:
        chosen = ["law"]  # --gamma is the tracking law's share of the PD gains
    if len(chosen) > 1:
        raise BadInput("give one of --L, --gamma, --inversion and --law")
    if not chosen and paper_gain is None and experiment is None:
        raise BadInput("give one of --L, --gamma, --inversion and --law (or --from)")
    if experiment is not None and not chosen:
        spec = law_spec(experiment.law)
    else:
        spec = _chosen_law(args, setup, paper_gain)
        if experiment is not None:
            notes.append(f"--{chosen[0].lower() if chosen[0] != 'L' else 'L'} overrides the "
                         f"file's law ({law_spec(experiment.law)['kind']})")  # fmt: skip
    if args.delay is not None:
        if args.delay < 0:
            raise BadInput(f"--delay must be a whole number of samples >= 0, got {args.delay}")
        samples = setup.settings.samples
        if args.delay >= samples:
            raise BadInput(f"--delay ({args.delay} samples) must be shorter than the trial "
                           f"({samples} samples, {setup.settings.duration:g} s)")  # fmt: skip
        if experiment is not None and spec.get("delay_samples", 0) != args.delay:
            notes.append(f"--delay {args.delay} overrides the file's lead "
                         f"({spec.get('delay_samples', 0)} samples)")  # fmt: skip
        spec["delay_samples"] = args.delay
    spec.setdefault("delay_samples", 0)
    if args.q_cutoff:
        if spec["kind"] == "pd":
            raise BadInput("--q-cutoff: the PD loop alone learns nothing to filter")
        if "q_cutoff_hz" in spec:
            notes.append(f"--q-cutoff {args.q_cutoff} overrides the law's own Q-filter "
                         f"({spec['q_cutoff_hz']} Hz)")  # fmt: skip
        spec["q_cutoff_hz"] = parse_cutoffs(args.q_cutoff)
        nyquist_hz = 0.5 * setup.settings.sampling_rate
        if any(c is not None and not 0 < c < nyquist_hz for c in spec["q_cutoff_hz"]):
            raise BadInput(f"--q-cutoff must lie in (0, {nyquist_hz:g}) Hz, got {args.q_cutoff}")
        spec["q_order"] = 4 if args.q_order is None else args.q_order
    elif args.q_order is not None:
        raise BadInput("--q-order is the order of the Q-filter of --q-cutoff: give --q-cutoff too, "
                       "or drop --q-order")  # fmt: skip
    return spec


def _chosen_law(args: argparse.Namespace, setup: Any, paper_gain: Any) -> dict[str, Any]:
    from ilic.laws.norm_optimal import NormOptimalLaw
    from ilic.laws.specs import law_spec
    from ilic.laws.tracking import TrackingLaw

    needs_gains = args.inversion is not None or args.law in ("norm_optimal", "tracking")
    if needs_gains and args.source is None and (args.Kp is None or args.Kv is None):
        what = "--inversion" if args.inversion is not None else f"--law {args.law}"
        raise BadInput(f"{what} needs the rig's PD gains --Kp and --Kv (or --from)")
    if args.inversion is not None:
        if not 0 < args.inversion < 2:
            raise BadInput(f"--inversion (γ) must be in (0, 2), got {args.inversion}")
        gains = setup.gains
        return {"kind": "plant_inversion", "rate": args.inversion,
                "Kp": gains.stiffness.tolist(), "Kv": gains.damping.tolist(),
                "contact_stiffness": "estimate"}  # fmt: skip
    if args.law == "pd":
        return {"kind": "pd"}
    if args.law == "norm_optimal":
        return law_spec(NormOptimalLaw.for_setup(setup))
    if args.law == "tracking":
        rate = 1.0 if args.gamma is None else args.gamma
        return law_spec(TrackingLaw.for_setup(setup, rate))
    if args.gamma is not None:
        return {"kind": "model_based", "gamma": args.gamma}
    gain = paper_gain if args.L is None else parse_gain(args.L, setup.robot.nv, setup.task.dim)
    return {"kind": "constant", "L": np.asarray(gain).tolist()}


def measurement_options(
    args: argparse.Namespace, experiment: Any, setup: Any, notes: list[str]
) -> Any:
    """How the learner reads a log: the experiment's measurement (as ``ilic run`` uses it), or
    the defaults above, with the options given replacing theirs."""
    from dataclasses import replace

    from ilic.laws.measurement import Measurement
    from ilic.learner import default_measurement

    fs = setup.settings.sampling_rate
    if experiment is not None:
        base = experiment.measurement or default_measurement(fs)
    else:
        base = Measurement(float(DEFAULT_CUTOFF), "fft", DEFAULT_CONTACT_THRESHOLD)
    changes: dict[str, Any] = {}
    if args.differentiation is not None:
        changes["differentiation"] = args.differentiation
        if args.differentiation == "central":
            changes["cutoff_hz"] = None
            changes["filter_force"] = False
    if args.cutoff is not None:
        try:
            values = [float(c) for c in args.cutoff.split(",")]
        except ValueError:
            raise BadInput(f"--cutoff: cannot read {args.cutoff!r} (Hz, or one per axis)") from None
        if len(values) not in (1, setup.task.dim):
            raise BadInput(
                f"--cutoff: give one cutoff or one per task axis ({setup.task.dim}), got "
                f"{len(values)}"
            )
        changes["cutoff_hz"] = values[0] if len(values) == 1 else tuple(values)
    if args.contact_threshold is not None:
        if not args.contact_threshold >= 0:
            raise BadInput(f"--contact-threshold must be >= 0, got {args.contact_threshold}")
        changes["contact_threshold"] = args.contact_threshold
    if args.filter_force is not None:
        changes["filter_force"] = args.filter_force
    for option, key, kind in (("--end-window", "end_window", float),
                              ("--end-degree", "end_degree", int)):  # fmt: skip
        text = getattr(args, key)
        if text is None:
            continue
        try:
            values = [kind(v) for v in text.split(",")]
        except ValueError:
            raise BadInput(f"{option}: cannot read {text!r} (one value, or one per axis)") from None
        if len(values) not in (1, setup.task.dim):
            raise BadInput(f"{option}: give one value or one per task axis ({setup.task.dim}), "
                           f"got {len(values)}")  # fmt: skip
        changes[key] = values[0] if len(values) == 1 else tuple(values)
    differentiation = changes.get("differentiation", base.differentiation)
    if differentiation != "fft":
        options = (("--cutoff", "cutoff"), ("--end-window", "end_window"),
                   ("--end-degree", "end_degree"))  # fmt: skip
        given = [option for option, key in options if getattr(args, key) is not None]
        if given:
            raise BadInput(f"{given[0]} is a setting of the FFT derivatives; --differentiation "
                           f"{differentiation} reads none: drop {given[0]}")
    if differentiation == "fft" and changes.get("cutoff_hz", base.cutoff_hz) is None:
        changes["cutoff_hz"] = float(DEFAULT_CUTOFF)
    if changes.get("filter_force", base.filter_force) and differentiation != "fft":
        raise BadInput("--filter-force needs --differentiation fft")
    if experiment is not None:
        for key, value in changes.items():
            if getattr(base, key) != value:
                option = {"cutoff_hz": "--cutoff", "contact_threshold": "--contact-threshold",
                          "filter_force": "--filter-force", "end_window": "--end-window",
                          "end_degree": "--end-degree",
                          "differentiation": "--differentiation"}[key]  # fmt: skip
                notes.append(f"{option} {value} overrides the file's {key} "
                             f"({getattr(base, key)})")  # fmt: skip
    try:
        return replace(base, **changes)
    except InputError as error:
        if str(error).startswith("cutoff_hz"):
            raise BadInput(f"--cutoff: {error}") from error
        raise


def identification_options(
    args: argparse.Namespace, experiment: Any, setup: Any, notes: list[str]
) -> Any:
    """How the learner identifies the surface: the experiment's (or an estimate), the
    ``--environment``'s plane as the prior, and the contact options given."""
    from dataclasses import replace

    from ilic.environments.compliant_surface import CompliantSurface
    from ilic.laws.surface_identification import SurfaceIdentification

    base = SurfaceIdentification()
    if experiment is not None and experiment.identification is not None:
        base = experiment.identification
    environment = setup.environment
    plane = environment if isinstance(environment, CompliantSurface) else None
    if experiment is None and plane is not None:  # --environment: the prior, not ignored
        base = SurfaceIdentification("estimate", plane.stiffness, plane.normal,
                                     offset=plane.offset)  # fmt: skip
        notes.append(f"--environment: the identification starts from its plane (k "
                     f"{plane.stiffness:g} N/m), kept where a log cannot be fitted")  # fmt: skip
    normal = base.normal
    if args.contact_normal is not None:
        if args.contact_normal == "surface":
            if plane is None:
                raise BadInput("--contact-normal surface needs a plane (--environment, or the "
                               "file's [environment])")  # fmt: skip
            normal = plane.normal
        else:
            try:
                normal = np.array([float(c) for c in args.contact_normal.split(",")])
            except ValueError:
                raise BadInput(f"--contact-normal: cannot read {args.contact_normal!r} (one "
                               "number per task axis, or 'surface')") from None  # fmt: skip
    if args.contact_stiffness is not None:
        chosen = SurfaceIdentification.from_option(args.contact_stiffness, normal)
        if args.contact_stiffness == "estimate" and base.stiffness is not None:
            chosen = replace(chosen, stiffness=base.stiffness)  # the prior stays
    else:
        chosen = replace(base, normal=normal)
    chosen.check_task(setup.task)
    if experiment is not None and chosen.describe() != base.describe():
        notes.append(f"--contact-stiffness/--contact-normal override the file's surface "
                     f"identification ({base.mode})")  # fmt: skip
    return chosen


def safeguard_options(args: argparse.Namespace, experiment: Any, notes: list[str]) -> Any:
    from dataclasses import replace

    from ilic.laws.safeguard import Safeguard

    base = Safeguard()
    if experiment is not None and experiment.safeguard is not None:
        base = experiment.safeguard
    if args.safeguard is None or args.safeguard == base.enabled:
        return base
    if experiment is not None:
        notes.append(f"--{'no-' if not args.safeguard else ''}safeguard overrides the file's "
                     "safeguard")  # fmt: skip
    return replace(base, enabled=args.safeguard)


#: learn-init's limit options and the Limits fields they set.
LIMIT_OPTIONS = {"effort_limit": "effort", "effort_margin": "effort_margin",
                 "torque_rate": "torque_rate", "max_force": "contact_force",
                 "joint_margin": "joint_margin", "max_step": "feedforward_step",
                 "limits_mode": "mode"}  # fmt: skip


def limits_options(
    args: argparse.Namespace, experiment: Any, setup: Any, notes: list[str]
) -> Any:
    """The limits the learner keeps: the experiment's ``[limits]``, the options replacing its
    values (one line each that names what it overrides); None without any."""
    from dataclasses import replace

    from ilic.limits import Limits

    base = None if experiment is None else experiment.limits
    changes: dict[str, Any] = {}
    for option, key in LIMIT_OPTIONS.items():
        text = getattr(args, option)
        if text is None:
            continue
        flag = "--" + option.replace("_", "-")
        if key in ("effort_margin", "contact_force", "mode"):
            changes[key] = text
        elif key == "effort" and text == "urdf":
            changes[key] = "urdf"
        else:
            try:
                values = [float(v) for v in str(text).split(",")]
            except ValueError:
                raise BadInput(f"{flag}: cannot read {text!r} (one number, or one per "
                               "joint)") from None  # fmt: skip
            changes[key] = values[0] if len(values) == 1 else np.array(values)
        if base is not None:
            notes.append(f"{flag} {text} overrides the file's limits.{key}")
    if not changes:
        return base
    try:
        limits = replace(base, **changes) if base is not None else Limits(**changes)
        limits.resolve(setup.robot)
    except InputError as error:
        raise BadInput(f"limits: {error}") from error
    check_force_limit(limits, setup)
    return limits


def check_force_limit(limits: Any, setup: Any) -> None:
    """A force limit below the target's peak F_e: say so before learning."""
    from ilic.environments.free_space import FreeSpace
    from ilic.sim.ideal_response import ideal_response

    if limits.contact_force is None or isinstance(setup.environment, FreeSpace):
        return
    peak = float(setup.task.force_magnitude(ideal_response(setup).force).max(initial=0.0))
    try:
        limits.check_target_force(peak)
    except InputError as error:
        raise BadInput(f"--max-force: {error}") from error


def describe_limits(resolved: Any) -> str:
    """The resolved limits in one line (joints with a bound only)."""
    parts = []
    for name, values, unit in (("|u|", resolved.effort, "N m"),
                               ("|du/dt|", resolved.torque_rate, "N m/s"),
                               ("|m step|", resolved.feedforward_step, "N m")):  # fmt: skip
        finite = [f"{v:.4g}" for v in values if np.isfinite(v)]
        if finite:
            parts.append(f"{name} <= {','.join(finite)} {unit}")
    if np.isfinite(resolved.contact_force):
        parts.append(f"|F| <= {resolved.contact_force:g} N")
    if np.any(np.isfinite(resolved.lower)):
        parts.append("joint margins kept")
    return "; ".join(parts)
