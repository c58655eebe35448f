"""Target impedance (eq. 9) and impedance error (eqs. 13, 44)."""

from __future__ import annotations

import numpy as np
import pytest

from ilic.errors import InputError
from ilic.impedance import TargetImpedance

PAPER = TargetImpedance([50.0, 40.0, 40.0], [200.0, 200.0, 200.0], [800.0, 1000.0, 1000.0])


def test_paper_target_poles() -> None:
    """Eq. 60 per axis: s² + (C/M)s + K/M; joint 1: s² + 4s + 16 → −2 ± 2√3 j."""
    poles = np.sort_complex(PAPER.poles())
    assert np.all(poles.real < 0)
    assert np.any(np.isclose(poles, -2 + 2 * np.sqrt(3) * 1j))


def test_error_forms() -> None:
    rng = np.random.default_rng(13)
    x, xd, xdd, f, r, rd, rdd, fd = rng.normal(size=(8, 10, 3))
    w13 = PAPER.error(x, xd, xdd, f, r, rd, rdd)
    expected = -xdd * [50, 40, 40] + (rd - xd) * 200 + (r - x) * [800, 1000, 1000] + f
    np.testing.assert_allclose(w13, expected)
    w44 = PAPER.error(x, xd, xdd, f, r, rd, rdd, form="eq44", desired_force=fd)
    np.testing.assert_allclose(w44, (rdd - xdd) * [50, 40, 40] + (rd - xd) * 200
                               + (r - x) * [800, 1000, 1000] - (fd - f))  # fmt: skip


def test_bad_targets() -> None:
    with pytest.raises(InputError, match="not asymptotically stable"):
        TargetImpedance([1.0], [-1.0], [1.0])
    with pytest.raises(InputError, match="not asymptotically stable"):
        TargetImpedance([1.0, 1.0], [1.0, 1.0], [1.0, 0.0])
    with pytest.raises(InputError, match=r"inertia \(M_m\) must be positive definite"):
        TargetImpedance([1.0, -1.0], [1.0, 1.0], [1.0, 1.0])
    with pytest.raises(InputError, match=r"stiffness \(K_m\) must be a \(2, 2\) matrix"):
        TargetImpedance([1.0, 1.0], [1.0, 1.0], [1.0, 1.0, 1.0])
    with pytest.raises(InputError, match=r"damping \(C_m\) must be finite"):
        TargetImpedance([1.0], [np.nan], [1.0])
