"""How the tables of measured figures write a number: significant digits, powers of ten as
·10ⁿ, reductions as ×, spans as ``first → last unit (×)`` (the README's and docs' tables,
:mod:`ilic.experiments.report`)."""

from __future__ import annotations

import numpy as np


def number(value: float, digits: int = 3) -> str:
    """A figure with ``digits`` significant digits, powers of ten as ·10ⁿ."""
    value = float(value)
    if not np.isfinite(value):
        return "—"
    if value == 0:
        return "0"
    exponent = int(np.floor(np.log10(abs(value))))
    if -3 <= exponent < 4:
        decimals = max(digits - 1 - exponent, 0)
        return f"{value:.{decimals}f}"
    mantissa = value / 10.0**exponent
    superscript = str(exponent).translate(str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹"))
    return f"{mantissa:.{digits - 1}f}·10{superscript}"


def times(value: float) -> str:
    """A reduction factor: 2 significant digits below 100, else whole or ·10ⁿ."""
    return number(value, 2 if value < 100 else 3) + "×"


def span(first: float, last: float, unit: str) -> str:
    """``first → last unit (first/last×)``."""
    return f"{number(first)} → {number(last)} {unit} ({times(first / last)})"
