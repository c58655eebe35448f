"""Maps of a sweep over two of its axes: where learning converged monotonically, where it
converged after growing, where it diverged (the simulated outcome, :mod:`ilic.sweep.point`),
with the boundaries the gain checks predicted before the runs drawn over it: eq. 17's
p = 1 (Theorem 1 asks p < 1) and the monotonic-convergence check's worst factor ρ = 1
(:mod:`ilic.analysis.monotonic`). :func:`agreement` counts how the predictions fared.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ilic.errors import InputError, SweepError
from ilic.sweep.axis import Axis
from ilic.sweep.point import OUTCOMES, PREDICTION_TOLERANCE
from ilic.sweep.store import SweepResults

COLOURS = {
    "monotonic": "#2a9d8f",
    "converged_after_growth": "#e9c46a",
    "diverged": "#e76f51",
    "error": "#9e9e9e",
}
LABELS = {
    "monotonic": "converged monotonically",
    "converged_after_growth": "converged after growing",
    "diverged": "diverged",
    "error": "error (not computed)",
}


def axis_of(results: SweepResults, name: str) -> dict[str, Any]:
    """The axis description named ``name``, or the one whose name contains it."""
    axes = results.axes
    exact = [a for a in axes if a["name"] == name]
    if exact:
        return exact[0]
    partial = [a for a in axes if name in a["name"]]
    if len(partial) == 1:
        return partial[0]
    names = ", ".join(repr(a["name"]) for a in axes)
    if partial:
        matches = ", ".join(a["name"] for a in partial)
        raise SweepError(f"axis {name!r} matches several axes ({matches}); axes: {names}")
    raise SweepError(f"no axis {name!r} in {results.path}; axes: {names}")


def selected(
    results: SweepResults, x: str, y: str, where: Mapping[str, Any] | None = None
) -> tuple[dict[str, Any], dict[str, Any], list[dict[str, Any]]]:
    """(x axis, y axis, the rows at ``where``); SweepError if the rows still vary along an
    axis that is neither x nor y (the message lists its values)."""
    x_axis, y_axis = axis_of(results, x), axis_of(results, y)
    if x_axis["name"] == y_axis["name"]:
        raise SweepError(f"x and y are the same axis {x_axis['name']!r}")
    rows = list(results.rows)
    for name, value in (where or {}).items():
        axis = axis_of(results, name)
        rows = [r for r in rows if _same(r.get(axis["name"]), value)]
        if not rows:
            values = sorted({str(r.get(axis["name"])) for r in results.rows})
            raise SweepError(f"no row has {axis['name']} = {value!r}; values: {', '.join(values)}")
    for axis in results.axes:
        if axis["name"] in (x_axis["name"], y_axis["name"]):
            continue
        values = sorted({_shown(r.get(axis["name"])) for r in rows})
        if len(values) > 1:
            raise SweepError(
                f"the rows vary along {axis['name']!r} (values {', '.join(values)}): choose one "
                f"with where {axis['name']}=VALUE"
            )
    if not rows:
        raise SweepError(f"{results.path} has no rows")
    return x_axis, y_axis, rows


def _same(value: Any, wanted: Any) -> bool:
    if isinstance(value, int | float) and not isinstance(value, bool):
        try:
            return math.isclose(float(value), float(wanted), rel_tol=1e-9, abs_tol=1e-12)
        except (TypeError, ValueError):
            return False
    return str(value) == str(wanted)


def _shown(value: Any) -> str:
    return f"{value:.6g}" if isinstance(value, float) else str(value)


def agreement(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """How the predictions made before each run compare with its simulated outcome: for
    eq. 17 (holds: max p < 1) and for the monotonic check (predicts no growth: ρ ≤ 1),
    the simulated outcomes of the points on each side."""
    if isinstance(rows, str | bytes | Mapping) or not isinstance(rows, Sequence) or not all(
        isinstance(r, Mapping) for r in rows
    ):
        raise InputError(f"rows must be a list of results' rows (dicts), got {rows!r:.60}")

    def tally(group: list[Mapping[str, Any]]) -> dict[str, int]:
        out = {"points": len(group)}
        out.update({o: sum(1 for r in group if r.get("outcome") == o) for o in OUTCOMES})
        return out

    def split(key: str, good) -> dict[str, Any]:
        known = [r for r in rows if r.get(key) is not None and r.get("outcome") != "error"]
        return {
            "predicted_yes": tally([r for r in known if good(r[key])]),
            "predicted_no": tally([r for r in known if not good(r[key])]),
            "not_predicted": sum(1 for r in rows if r.get(key) is None),
        }

    return {
        "eq17": split("eq17_max_p", lambda p: p < 1.0),
        "monotonic_check": split("predicted_factor", lambda f: f <= 1.0 + PREDICTION_TOLERANCE),
        "outcomes": tally(list(rows)),
    }


def _coordinates(
    values: Sequence[Any], axis: dict[str, Any]
) -> tuple[np.ndarray, bool, list[str] | None]:
    """(plot coordinates, log, the labels of text values) of an axis' values: log10 for a
    log axis, else as numbers; text values are placed at 0, 1, 2, ... in sorted order."""
    if any(isinstance(v, str | bool) for v in values):
        order = sorted({str(v) for v in values})
        return np.array([order.index(str(v)) for v in values], dtype=float), False, order
    numbers = np.array([float(v) for v in values])
    log = bool(axis.get("log")) or _geometric(numbers)
    return (np.log10(numbers) if log else numbers), log, None


def _geometric(numbers: np.ndarray) -> bool:
    """Listed positive values spaced by a constant ratio (at least three, over a decade)."""
    unique = np.unique(numbers)
    if len(unique) < 3 or unique[0] <= 0 or unique[-1] / unique[0] < 10:
        return False
    ratios = unique[1:] / unique[:-1]
    return bool(np.allclose(ratios, ratios[0], rtol=1e-6))


def _label(axis: dict[str, Any], base: Mapping[str, Any]) -> str:
    text = axis["name"]
    if axis.get("scale"):
        try:
            described = Axis(axis["field"], values=(1.0,), index=tuple(axis["index"]),
                             scale=True, name=axis["name"])  # fmt: skip
            text += f" (x {described.base_value(base):.6g})"
        except SweepError:
            pass
    return text


def plot_map(
    results: SweepResults,
    path: str | os.PathLike,
    x: str | None = None,
    y: str | None = None,
    *,
    where: Mapping[str, Any] | None = None,
) -> Path:
    """Draw the map of ``results`` over axes ``x`` and ``y`` (default: the sweep's first two)
    into ``path`` (PNG, written atomically) and return it."""
    from ilic.io.files import write_atomically
    from ilic.viz.plots import pyplot

    if not isinstance(results, SweepResults):
        raise SweepError(f"results must be a sweep's results (ilic.sweep.read_results), got "
                         f"{type(results).__name__} {results!r}")  # fmt: skip
    axes = results.axes
    if len(axes) < 2 and (x is None or y is None):
        raise SweepError(f"a map needs two axes; the sweep has {len(axes)}: "
                         f"{', '.join(a['name'] for a in axes)}")  # fmt: skip
    x_axis, y_axis, rows = selected(results, x or axes[0]["name"], y or axes[1]["name"], where)
    plt = pyplot()
    from matplotlib.colors import BoundaryNorm, ListedColormap
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    u, x_log, x_text = _coordinates([r[x_axis["name"]] for r in rows], x_axis)
    v, y_log, y_text = _coordinates([r[y_axis["name"]] for r in rows], y_axis)
    category = np.array([OUTCOMES.index(r.get("outcome") or "error") for r in rows])
    figure, panel = plt.subplots(figsize=(7.6, 5.6))
    cmap = ListedColormap([COLOURS[o] for o in OUTCOMES])
    norm = BoundaryNorm(np.arange(len(OUTCOMES) + 1) - 0.5, len(OUTCOMES))
    us, vs = np.unique(u), np.unique(v)
    grid = len(us) * len(vs) == len(rows) and len(us) > 1 and len(vs) > 1
    if grid:
        iu, iv = np.searchsorted(us, u), np.searchsorted(vs, v)
        full = np.full((len(vs), len(us)), np.nan)
        full[iv, iu] = category
        panel.pcolormesh(_edges(us), _edges(vs), np.ma.masked_invalid(full), cmap=cmap,
                         norm=norm, edgecolors="white", linewidth=0.6)  # fmt: skip
    else:
        panel.scatter(u, v, c=category, cmap=cmap, norm=norm, s=110, marker="s",
                      edgecolors="white", linewidths=0.6)  # fmt: skip
    handles: list[Any] = [
        Patch(color=COLOURS[o], label=f"{LABELS[o]} ({int((category == i).sum())})")
        for i, o in enumerate(OUTCOMES) if (category == i).any()
    ]  # fmt: skip
    for key, level, style, name, symbol in (
        ("eq17_max_p", 1.0, "--", "eq. 17", "p"),
        ("predicted_factor", 1.0 + PREDICTION_TOLERANCE, "-", "monotonic check", "ρ"),
    ):
        values = np.array([np.nan if r.get(key) is None else float(r[key]) for r in rows])
        known = np.isfinite(values)
        if not known.any():
            handles.append(Line2D([], [], color="black", linestyle=style,
                                  label=f"{name}: not predicted for this law"))  # fmt: skip
            continue
        low, high = float(np.nanmin(values)), float(np.nanmax(values))
        if low >= level or high < level:
            side = "holds" if high < level else "fails"
            extreme = f"max {symbol} = {high:.3g}" if high < level else f"min {symbol} = {low:.3g}"
            handles.append(Line2D([], [], color="black", linestyle=style,
                                  label=f"{name} {side} at every point ({extreme})"))  # fmt: skip
            continue
        if grid:
            field = np.full((len(vs), len(us)), np.nan)
            field[iv, iu] = values
            panel.contour(us, vs, field, levels=[level], colors="black", linestyles=style,
                          linewidths=1.8)  # fmt: skip
        elif known.sum() >= 3:
            panel.tricontour(u[known], v[known], values[known], levels=[level], colors="black",
                             linestyles=style, linewidths=1.8)  # fmt: skip
        rule = "p = 1 (p < 1 predicted to converge)" if key == "eq17_max_p" else (
            "ρ = 1 (ρ ≤ 1 predicted monotonic)")  # fmt: skip
        handles.append(Line2D([], [], color="black", linestyle=style, linewidth=1.8,
                              label=f"{name}: {rule}"))  # fmt: skip
        marked = known & ((values >= level) if key == "eq17_max_p" else (values <= level))
        if marked.any():  # the side of the line, point by point
            marker = "x" if key == "eq17_max_p" else "o"
            panel.scatter(u[marked], v[marked], marker=marker, s=14, color="black",
                          linewidths=0.8, zorder=3)  # fmt: skip
            what = "eq. 17 fails here (p ≥ 1)" if key == "eq17_max_p" else (
                "ρ ≤ 1 here (no growth predicted)")  # fmt: skip
            handles.append(Line2D([], [], color="black", marker=marker, linestyle="none",
                                  markersize=4, label=what))  # fmt: skip
    base = results.metadata.get("identity", {}).get("experiment", {})
    _ticks(panel.xaxis, us, x_log, x_text)
    _ticks(panel.yaxis, vs, y_log, y_text)
    panel.set_xlabel(_label(x_axis, base) + (" (log)" if x_log else ""))
    panel.set_ylabel(_label(y_axis, base) + (" (log)" if y_log else ""))
    sweep = results.metadata.get("sweep", {})
    described = sweep.get("base", {})
    fixed = ", ".join(f"{k} = {_shown(v)}" for k, v in (where or {}).items())
    panel.set_title(
        f"{sweep.get('name')}: {Path(str(sweep.get('experiment'))).stem}, "
        f"{described.get('law')} law, "
        f"{described.get('scenario') or 'model'} plant, K = {sweep.get('trials')} trials"
        + (f"\n{fixed}" if fixed else ""),
        fontsize=10,
    )
    panel.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2,
                 fontsize=8, frameon=False)  # fmt: skip
    figure.tight_layout()
    target = Path(path)
    try:
        write_atomically(target, lambda stream: figure.savefig(stream, dpi=130, format="png"))
    finally:
        plt.close(figure)
    return target


def _edges(centres: np.ndarray) -> np.ndarray:
    """Cell edges halfway between sorted centres (in plot coordinates)."""
    mid = (centres[1:] + centres[:-1]) / 2
    return np.concatenate([[2 * centres[0] - mid[0]], mid, [2 * centres[-1] - mid[-1]]])


def _ticks(axis, centres: np.ndarray, log: bool, text: list[str] | None) -> None:
    """Ticks at the sampled values for up to 12 of them (log axes labelled in units, text
    values by their text)."""
    from matplotlib.ticker import FixedLocator, FuncFormatter

    if text is not None:
        axis.set_major_locator(FixedLocator(np.arange(len(text))))
        axis.set_major_formatter(FuncFormatter(lambda value, _: text[int(round(value))]))
        return
    if len(centres) <= 12:
        axis.set_major_locator(FixedLocator(centres))
    if log:
        axis.set_major_formatter(FuncFormatter(lambda value, _: f"{10**value:.3g}"))
