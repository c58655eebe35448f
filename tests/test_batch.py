"""Batched trials equal the one-by-one simulator (ilic.run_trial) to rounding."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from ilic.batch import learn_many, run_trials
from ilic.errors import InputError
from ilic.experiments import tt3000_paper
from ilic.learning import learn
from ilic.perturbations import Perturbations
from ilic.sensing import Sensing
from ilic.setup import FeedbackGains
from ilic.simulator import run_trial


@pytest.fixture(scope="module")
def sweep():
    experiment = tt3000_paper()
    base = experiment.setup
    setups = [
        base,
        replace(base, gains=FeedbackGains(base.gains.stiffness * 1.2, base.gains.damping)),
        replace(base, environment=None, perturbations=Perturbations(initial_state=1e-3,
                                                                     dynamics=2.0, seed=4)),
    ]  # fmt: skip
    return experiment, setups


def test_batched_trials_equal_sequential(sweep) -> None:
    _, setups = sweep
    rng = np.random.default_rng(0)
    feedforwards = [rng.normal(scale=5.0, size=(3600, 3)) for _ in setups]
    batched = run_trials(setups, feedforwards, trial=2)
    for setup, m, record in zip(setups, feedforwards, batched, strict=True):
        plain = run_trial(setup, m, trial=2)
        for name in ("q", "v", "a", "u", "force", "w", "w_measured", "contact"):
            np.testing.assert_allclose(getattr(record, name), getattr(plain, name),
                                       rtol=1e-10, atol=1e-9, err_msg=name)  # fmt: skip


def test_learn_many_equals_learn(sweep) -> None:
    experiment, setups = sweep
    laws = [experiment.law] * len(setups)
    histories = learn_many(setups[:2], laws[:2], 3)
    for setup, law, history in zip(setups[:2], laws[:2], histories, strict=True):
        alone = learn(setup, law, 3, progress=False)
        np.testing.assert_allclose(history.stacked("w"), alone.stacked("w"), rtol=1e-9, atol=1e-8)


def test_unsupported_setups(sweep) -> None:
    _, setups = sweep
    with pytest.raises(InputError, match=r"setups\[1\]: the batched path does not model sensing"):
        run_trials([setups[0], replace(setups[0], sensing=Sensing(derivative_cutoff_hz=5.0))])
    with pytest.raises(InputError, match="setups must not be empty"):
        run_trials([])
