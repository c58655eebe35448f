"""The safeguard (ilic.laws.safeguard, docs/safeguard.md) on sequences of trials whose figures
are given: it acts only after ``patience`` growing trials in a row from trial ``start`` on,
returns to the best trial's feedforwards at the reduced rate (never below the floor), scales
every later update by that rate, keeps its state through a JSON round trip, and refuses
settings that make no sense."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ilic.errors import InputError
from ilic.laws.safeguard import Safeguard, SafeguardState


def run(safeguard: Safeguard, rms_per_trial: list[list[float]]):
    """Feed trials k = 0, 1, ... (3 samples, 1 joint), the law proposing m_k + 1;
    return the feedforwards handed over, the actions and the state."""
    state = SafeguardState()
    handed, actions = [], []
    applied = np.zeros((3, 1))
    for rms in rms_per_trial:
        proposed = applied + 1.0
        following, action = safeguard.step(state, np.array(rms), 10.0, applied, proposed)
        handed.append(following)
        actions.append(action)
        applied = following
    return handed, actions, state


def test_it_acts_after_two_growing_trials_in_a_row_and_returns_to_the_best() -> None:
    rms = [[10.0], [5.0], [2.0], [1.0], [1.6], [1.7], [1.0]]
    handed, actions, state = run(Safeguard(), rms)
    assert actions[:5] == [None] * 5  # trial 4 grows (1.6x its best), one trial is not enough
    action = actions[5]
    assert action["trial"] == 5 and action["best"] == 3 and action["rate"] == 0.5
    assert action["action"] == "returned to trial 3's feedforward; learning rate 1 -> 0.5"
    assert action["reason"] == "RMS ŵ on axis 0 1.7x its best in 2 trials in a row"
    # m_6 = m_b + α (L_b − m_b): trial 3 ran with m = 3 and the law proposed 4
    np.testing.assert_allclose(handed[5], 3.5)
    # afterwards every update is scaled by α: m_7 = m_6 + 0.5 (m_6 + 1 − m_6)
    np.testing.assert_allclose(handed[6], handed[5] + 0.5)
    assert state.rate == 0.5 and state.actions == [action]


def test_a_single_growing_trial_and_the_first_trials_are_left_alone() -> None:
    # trial 1 and 2 grow (ILC may rise at first), but before trial `start` nothing is counted
    _, actions, _ = run(Safeguard(start=3), [[1.0], [2.0], [3.0], [0.5], [0.9], [0.4]])
    assert actions == [None] * 6


def test_the_rate_never_falls_below_the_floor_and_disabled_it_only_watches() -> None:
    rms = [[1.0], [0.5]] + [[2.0]] * 12
    _, actions, state = run(Safeguard(reduction=0.5, floor=0.2), rms)
    rates = [a["rate"] for a in actions if a]
    assert rates == [0.5, 0.25, 0.2, 0.2, 0.2] and state.rate == 0.2
    handed, actions, state = run(Safeguard(enabled=False), rms)
    assert all(a is None for a in actions) and state.rate == 1.0
    np.testing.assert_allclose(handed[-1], len(rms))  # the law's own updates, untouched


def test_its_state_survives_a_json_round_trip() -> None:
    _, _, state = run(Safeguard(), [[10.0], [5.0], [2.0], [1.0], [1.6], [1.7]])
    text = json.dumps(state.to_dict())
    back = SafeguardState.from_dict(json.loads(text), state.arrays())
    assert back.to_dict() == state.to_dict()
    np.testing.assert_array_equal(back.best_applied, state.best_applied)
    np.testing.assert_array_equal(back.best_proposed, state.best_proposed)


@pytest.mark.parametrize(
    ("settings", "message"),
    [
        (dict(growth=1.0), "growth"),
        (dict(patience=0), "patience"),
        (dict(reduction=1.5), "reduction"),
        (dict(floor=0.0), "floor"),
    ],
)
def test_settings_that_make_no_sense_are_refused(settings, message) -> None:
    with pytest.raises(InputError, match=message):
        Safeguard(**settings)
