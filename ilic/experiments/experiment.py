"""The Experiment type: a ready setup and learning law, with the ideal response it should
converge to.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from ilic import _validation as check
from ilic.errors import InputError
from ilic.io.history import History
from ilic.laws.base import UpdateLaw
from ilic.laws.measurement import Measurement
from ilic.laws.safeguard import Safeguard
from ilic.laws.surface_identification import SurfaceIdentification
from ilic.limits import Limits
from ilic.sim.ideal_response import IdealResponse, ideal_response
from ilic.sim.setup import Setup


@dataclass(frozen=True)
class Experiment:
    """A ready setup and learning law, with the ideal response it should converge to.

    ``measurement`` is how the learner estimates each trial from its log (off-line
    derivatives, the force above which a sample is contact;
    :class:`~ilic.laws.measurement.Measurement`, None: :func:`ilic.learner.default_measurement`),
    ``identification`` how it identifies the surface and ``safeguard`` how it watches itself
    (None: the defaults of :mod:`ilic.laws.surface_identification` and
    :mod:`ilic.laws.safeguard`), ``limits`` what the arm tolerates (docs/limits.md; None:
    none).
    ``trials`` is how many trials a run learns for (``ilic run``); ``spec`` is the content of
    the experiment file it was built from (None when built in Python), which a run keeps in
    its history so that the history can be rebuilt into the same experiment."""

    name: str
    setup: Setup
    law: UpdateLaw
    notes: str
    trials: int = 25
    measurement: Measurement | None = None
    spec: dict[str, Any] | None = field(default=None, repr=False, compare=False)
    identification: SurfaceIdentification | None = None
    safeguard: Safeguard | None = None
    limits: Limits | None = None

    def __post_init__(self) -> None:
        check.folder_name(self.name, "name")  # it names the run's folder (out/NAME)
        check.instance(self.notes, str, "notes", "text")
        check.instance(self.setup, Setup, "setup", "an ilic.Setup")
        law = self.law
        if not all(callable(getattr(law, method, None)) for method in ("update", "describe")):
            raise InputError(
                "law must be a learning law with update(measured_trial) and describe() (e.g. "
                f"ilic.LearningLaw), got {type(law).__name__} {law!r}"
            )
        object.__setattr__(self, "trials", check.integer(self.trials, "trials", minimum=1))
        settings = self.setup.settings
        if self.measurement is not None:
            check.instance(self.measurement, Measurement, "measurement", "an ilic Measurement")
            self.measurement.check_grid(self.setup.task.dim, settings.samples,
                                        settings.sampling_rate)  # fmt: skip
        delay = getattr(law, "delay_samples", 0)
        if isinstance(delay, int) and delay >= settings.samples:
            raise InputError(f"law.delay_samples ({delay}) must be shorter than the trial "
                             f"({settings.samples} samples)")  # fmt: skip
        q_filter = getattr(law, "q_filter", None)
        if callable(getattr(q_filter, "check_grid", None)):
            q_filter.check_grid(self.setup.robot.nv, settings.samples, settings.sampling_rate)
        if self.spec is not None:
            check.instance(self.spec, dict, "spec", "a mapping (an experiment file's content)")
        if self.identification is not None:
            check.instance(self.identification, SurfaceIdentification, "identification",
                           "an ilic SurfaceIdentification")  # fmt: skip
            self.identification.check_task(self.setup.task)
        if self.safeguard is not None:
            check.instance(self.safeguard, Safeguard, "safeguard", "an ilic Safeguard")
        if self.limits is not None:
            check.instance(self.limits, Limits, "limits", "an ilic Limits")
            self.limits.resolve(self.setup.robot)

    def ideal(self) -> IdealResponse:
        """X_e, F_e of eqs. 21–22 for this setup."""
        return ideal_response(self.setup)

    def learn(self, trials: int | None = None, **options: Any) -> History:
        """:func:`ilic.learn` on this experiment's setup and law, the learner reading each
        trial's log as :attr:`measurement` says; ``trials`` defaults to :attr:`trials`,
        ``options`` are :func:`ilic.learn`'s (``path``, ``progress``, ``on_trial``, ...)."""
        from ilic.learning import learn

        options.setdefault("measurement", self.measurement)
        options.setdefault("identification", self.identification)
        options.setdefault("safeguard", self.safeguard)
        options.setdefault("limits", self.limits)
        return learn(self.setup, self.law, self.trials if trials is None else trials, **options)
