"""Sweeps without a cluster (ilic.sweep): axes and their fields, the sampling, the point a
worker runs (built from the experiment's content and the URDF text it is sent), the outcome
rules, the results file and its refusal of another sweep's points, the maps."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from ilic.errors import SweepError
from ilic.experiments.experiment_file import (
    build_experiment,
    bundled_experiment,
    read_experiment_file,
)
from ilic.sweep import (
    Axis,
    Curve,
    ResultsStore,
    agreement,
    classify,
    design,
    experiment_fields,
    make_sweep,
    plot_map,
    read_results,
    read_sweep_file,
    run_point,
)
from ilic.sweep.runner import point_task, results_metadata

#: A small TT3000 point: 300 samples, plant-inversion law (the bundled file's), 3 trials.
SMALL = {"trial.samples": 300}


def small_sweep(axes, **options):
    return make_sweep("small", "tt3000", axes, trials=options.pop("trials", 3),
                      fixed={**SMALL, **options.pop("fixed", {})}, **options)  # fmt: skip


def run_in_process(sweep, point):
    return run_point(point_task(sweep, point, sweep.fingerprint()), sweep.files)


# -- axes and fields ------------------------------------------------------------------------


def test_an_axis_naming_a_field_the_experiment_lacks_lists_the_fields() -> None:
    fields = ", ".join(experiment_fields())
    with pytest.raises(SweepError) as caught:
        small_sweep([Axis("law.gama", values=(0.5,))])
    assert str(caught.value) == (
        f"<python>: axis 'law.gama': 'law.gama' is not a field of experiment 'tt3000'; "
        f"fields: {fields}"
    )
    assert "law.gamma" in fields and "plant.mass_scale" in fields and "gains.kp" in fields


def test_an_empty_axis_is_refused(tmp_path) -> None:
    with pytest.raises(SweepError) as caught:
        Axis("law.gamma", values=())
    assert str(caught.value) == "axis 'law.gamma': values is empty; give at least one value"
    file = tmp_path / "empty.toml"
    file.write_text('name = "e"\nexperiment = "tt3000"\n[[axis]]\nfield = "law.gamma"\n'
                    "values = []\n")  # fmt: skip
    with pytest.raises(SweepError) as caught:
        read_sweep_file(file)
    assert str(caught.value) == (
        f"{file}: axis 1: axis 'law.gamma': values is empty; give at least one value"
    )


def test_a_design_beyond_the_memory_budget_is_refused_before_it_is_made(tmp_path) -> None:
    """A count or a number of points that no memory holds is one line (the grid of two
    10⁵-value axes took all the machine's memory before)."""
    wide = Axis("law.gamma", low=0.1, high=1.0, count=100_000)
    deep = Axis("environment.stiffness", low=1.0, high=1e4, count=100_000)
    with pytest.raises(SweepError, match=r"^<python>: a sweep of 10000000000 points would need "
                                         r"about 41 TB, above the memory budget"):  # fmt: skip
        small_sweep([wide, deep])
    with pytest.raises(SweepError, match=r"a sweep of 1000000000000 points would need about"):
        small_sweep([Axis("law.gamma", low=0.1, high=1.0)], sampling="random", points=10**12)
    file = tmp_path / "huge.toml"
    file.write_text('name = "h"\nexperiment = "tt3000"\n[[axis]]\nfield = "law.gamma"\n'
                    "low = 0.1\nhigh = 1.0\ncount = 1000000000000\n")  # fmt: skip
    with pytest.raises(SweepError, match=rf"^{file}: a sweep of 1000000000000 points"):
        read_sweep_file(file)


def test_a_range_with_a_non_finite_bound_is_refused() -> None:
    for low, high in ((float("nan"), 1.0), (0.1, float("inf"))):
        with pytest.raises(SweepError, match=r"^axis 'law.gamma': (low|high) must be a finite "
                                             r"number, got (nan|inf)$"):  # fmt: skip
            Axis("law.gamma", low=low, high=high, count=2)


def test_the_entry_points_refuse_wrong_types() -> None:
    gamma = Axis("law.gamma", values=(0.5,))
    for make, message in [
        (lambda: make_sweep("s", 5, [gamma]), "experiment must be a bundled experiment's name "
         "or an experiment file, got int 5"),
        (lambda: make_sweep("s", "tt3000", None), "axes must be a list of ilic.sweep.Axis"),
        (lambda: make_sweep("s", "tt3000", [{"field": "law.gamma"}]), "axes must be a list"),
        (lambda: make_sweep("s", "tt3000", [gamma], fixed=[("law.gamma", 1)]), "fixed must be "
         "a mapping"),
        (lambda: make_sweep("s", "tt3000", [gamma], results=5), "results must be a path, got "
         "int 5"),
        (lambda: make_sweep("../x", "tt3000", [gamma]), "name names the default results file"),
        (lambda: Axis("law.gamma", values="0.5"), "values must be a list, got '0.5'"),
        (lambda: read_sweep_file(None), "a sweep file must be a path or a bundled sweep's name"),
        (lambda: read_results(None), "a results file must be a path, got NoneType None"),
        (lambda: design(None), "sweep must be an ilic.sweep.Sweep"),
        (lambda: plot_map(None, "map.png"), "results must be a sweep's results"),
    ]:  # fmt: skip
        with pytest.raises(SweepError, match=message):
            make()


def test_axis_values_are_checked_like_the_experiment_file_s_own() -> None:
    with pytest.raises(SweepError, match=r"law.gamma must be a number, got 'fast'"):
        small_sweep([Axis("law.gamma", values=("fast",))])
    with pytest.raises(SweepError) as caught:
        small_sweep([Axis("trial.sampling_rate", index=0, values=(100.0,))])
    assert str(caught.value) == (
        "axis 'trial.sampling_rate[0]': index 0 needs a list at trial.sampling_rate, got 244.0"
    )
    with pytest.raises(SweepError) as caught:
        small_sweep([Axis("environment.damping", scale=True, values=(2.0,))])
    assert str(caught.value) == (
        "axis 'environment.damping scale': the base experiment does not give "
        "environment.damping, so it has no value to scale; set it in the sweep's [set] table "
        "or sweep whole values"
    )
    with pytest.raises(SweepError, match=r"a grid needs count"):
        design(small_sweep([Axis("law.gamma", low=0.1, high=0.9)]))


def test_a_scale_multiplies_the_base_value_at_its_index() -> None:
    sweep = small_sweep([Axis("gains.kp", index=0, scale=True, values=(0.25, 2.0))])
    assert [a.name for a in sweep.axes] == ["gains.kp[0] scale"]
    base_kp = sweep.base.get("gains", "kp")
    for point in design(sweep):
        setup = build_experiment(sweep.experiment_at(point.values)).setup
        scale = point.values["gains.kp[0] scale"]
        assert setup.gains.stiffness[0, 0] == pytest.approx(base_kp[0] * scale)
        assert setup.gains.stiffness[1, 1] == pytest.approx(base_kp[1])  # the other joints stay


def test_the_sweep_file_reads_the_set_table_and_the_bundled_map() -> None:
    sweep = read_sweep_file("tt3000_map")
    assert sweep.fixed == {"law.kind": "model_based", "law.q_cutoff": ["none"] * 3,
                           "plant.scenario": "realistic"}  # fmt: skip
    assert sweep.base.get("law", "kind") == "model_based" and sweep.trials == 20
    assert sweep.base.data["trials"] == 20
    points = design(sweep)
    assert len(points) == 64
    scales = sorted({p.values["gains.kp[0,0] scale"] for p in points})
    np.testing.assert_allclose(scales, np.geomspace(0.1, 10.0, 8))
    # its base's constant L goes with the law kind it replaces: every point builds
    from ilic.laws.specs import law_spec

    law = build_experiment(sweep.experiment_at(points[0].values)).law
    assert law_spec(law)["kind"] == "model_based"
    ideal = read_sweep_file("tt3000_map", fixed={"plant.scenario": "ideal"})
    assert ideal.base.get("plant", "scenario") == "ideal"
    assert ideal.fingerprint() != sweep.fingerprint()


# -- sampling -------------------------------------------------------------------------------


def test_a_grid_is_every_combination_first_axis_slowest() -> None:
    sweep = small_sweep([Axis("law.gamma", values=(0.2, 0.4, 0.6)),
                         Axis("gains.kp", index=0, scale=True, low=1.0, high=4.0, count=3,
                              log=True)])  # fmt: skip
    points = design(sweep)
    assert [p.index for p in points] == list(range(9))
    assert [(p.values["law.gamma"], p.values["gains.kp[0] scale"]) for p in points[:4]] == [
        (0.2, 1.0), (0.2, 2.0), (0.2, 4.0), (0.4, 1.0)
    ]  # fmt: skip
    assert len({p.key for p in points}) == 9


def test_a_latin_hypercube_puts_one_point_in_every_stratum_of_every_axis() -> None:
    """The definition of a Latin hypercube: with n points, each axis' range cut into n equal
    strata holds exactly one point in each."""
    n = 12
    sweep = small_sweep([Axis("law.gamma", low=0.1, high=1.3),
                         Axis("gains.kp", index=0, scale=True, low=0.5, high=8.0, log=True)],
                        sampling="latin_hypercube", points=n, seed=3)  # fmt: skip
    points = design(sweep)
    assert len(points) == n
    gamma = np.array([p.values["law.gamma"] for p in points])
    scale = np.array([p.values["gains.kp[0] scale"] for p in points])
    strata_gamma = np.floor((gamma - 0.1) / (1.3 - 0.1) * n).astype(int)
    strata_scale = np.floor(np.log(scale / 0.5) / np.log(8.0 / 0.5) * n).astype(int)
    assert sorted(strata_gamma) == list(range(n)) and sorted(strata_scale) == list(range(n))
    again = design(small_sweep(sweep.axes, sampling="latin_hypercube", points=n, seed=3))
    assert [p.key for p in again] == [p.key for p in points]  # the seed repeats it


def test_random_sampling_stays_in_the_ranges_and_picks_listed_values() -> None:
    sweep = small_sweep([Axis("law.gamma", low=0.1, high=0.9),
                         Axis("plant.scenario", values=("ideal", "realistic"))],
                        sampling="random", points=40, seed=1)  # fmt: skip
    points = design(sweep)
    gamma = [p.values["law.gamma"] for p in points]
    assert min(gamma) >= 0.1 and max(gamma) < 0.9
    assert {p.values["plant.scenario"] for p in points} == {"ideal", "realistic"}
    with pytest.raises(SweepError, match="random sampling needs points"):
        small_sweep(sweep.axes, sampling="random")


# -- the outcome rules ----------------------------------------------------------------------


def curve(*levels_per_axis):
    sup = np.array(levels_per_axis, dtype=float).T
    return Curve(sup, sup)


def test_levels_are_the_worst_axis_relative_to_its_own_trial_0() -> None:
    c = curve([100.0, 50.0, 10.0], [2.0, 1.5, 1.0], [0.0, 0.0, 0.0])
    np.testing.assert_allclose(c.levels, [1.0, 0.75, 0.5])  # the zero axis is left out
    assert c.growth() == (pytest.approx(0.75), 1)
    assert c.trials_to(2.0) == 2 and c.trials_to(10.0) is None


def test_the_outcomes() -> None:
    assert classify(curve([10.0, 8.0, 6.0, 6.1]), 0.05, None) == ("monotonic", None)
    assert classify(curve([10.0, 5.0, 7.0, 2.0]), 0.05, None) == (
        "converged_after_growth",
        "sup |ŵ| grew 1.4 x from trial 1 to 2, ended at 0.2 x its trial-0 level",
    )
    assert classify(curve([10.0, 5.0, 7.0, 12.0]), 0.05, None) == (
        "diverged", "sup |ŵ| ended at 1.2 x its trial-0 level after 4 trials"
    )  # fmt: skip
    assert classify(curve([10.0]), 0.05, "DivergenceError: trial 1 ...") == (
        "diverged", "DivergenceError: trial 1 ..."
    )  # fmt: skip


# -- a point as a worker runs it ------------------------------------------------------------


def test_a_point_s_row_and_eq17_s_closed_form() -> None:
    """The model-based L(q) = γ R J⁺ M_m⁻¹ in joint space without M_E gives eq. 17's
    I − L M_m J R⁻¹ = (1 − γ) I, so max p = |1 − γ| exactly."""
    sweep = small_sweep([Axis("law.gamma", values=(0.3, 1.4))],
                        fixed={"law.kind": "model_based"})  # fmt: skip
    for point in design(sweep):
        row = run_in_process(sweep, point)
        gamma = point.values["law.gamma"]
        assert row["eq17_max_p"] == pytest.approx(abs(1 - gamma), abs=1e-12)
        assert row["predicted_factor"] > 0 and row["compiled_loop"] is True
        assert row["trials_run"] == 3 and row["outcome"] in ("monotonic", "converged_after_growth",
                                                             "diverged")  # fmt: skip
        assert row["law.gamma"] == gamma and row["key"] == point.key
        assert row["seconds"] >= row["seconds_learning"] > 0
        assert set(row) >= {"final_sup_w[joint1]", "final_rms_w[joint3]", "first_sup_w[joint2]",
                            "largest_growth", "trials_to_10x", "saturated_share"}  # fmt: skip


def test_a_point_that_raises_or_diverges_is_a_row() -> None:
    sweep = small_sweep([Axis("law.gamma", values=(2.5,))])
    (row,) = [run_in_process(sweep, p) for p in design(sweep)]
    assert row["outcome"] == "error"
    assert row["reason"] == ("ExperimentFileError: small point 0: law: rate (γ) must be in "
                             "(0, 2) for 1 − γ to contract, got 2.5")  # fmt: skip
    sweep = small_sweep([Axis("law.L", values=(1e5,))], fixed={"law.kind": "constant"})
    (row,) = [run_in_process(sweep, p) for p in design(sweep)]
    assert row["outcome"] == "diverged"
    assert row["reason"].startswith("DivergenceError: trial 1 diverged")
    assert row["trials_run"] == 1  # the trials before the divergence are measured


def test_a_worker_builds_the_robot_from_the_urdf_text_it_is_sent(tmp_path) -> None:
    """The experiment names a URDF file; the sweep reads its text; the point runs after the
    file is gone, as on a worker that never had it."""
    from ilic.robot import load_robot

    urdf = tmp_path / "tt3000.urdf"
    shutil.copy(load_robot("tt3000").urdf_path, urdf)
    experiment = tmp_path / "arm.toml"
    text = read_experiment_file(bundled_experiment("tt3000")).data
    experiment.write_text(
        'name = "arm"\ntrials = 2\n[robot]\nurdf = "tt3000.urdf"\n[task]\nkind = "joint"\n'
        '[reference]\nkind = "paper"\n[target]\ninertia = [50.0, 40.0, 40.0]\n'
        "damping = [200.0, 200.0, 200.0]\nstiffness = [800.0, 1000.0, 1000.0]\n"
        f'[gains]\ndesign = "given"\nkp = {text["gains"]["kp"]}\nkv = {text["gains"]["kv"]}\n'
        '[law]\nkind = "plant_inversion"\n[trial]\nsampling_rate = 244.0\nsamples = 300\n'
    )
    sweep = make_sweep("urdf", experiment, [Axis("law.gamma", values=(0.5,))])
    assert sweep.files["robot.urdf"] == urdf.read_text()
    assert sweep.identity()["experiment"]["robot"]["urdf"].startswith("sha256:")
    urdf.unlink()
    (row,) = [run_in_process(sweep, p) for p in design(sweep)]
    assert row["outcome"] != "error", row["reason"]
    assert row["trials_run"] == 2 and row["eq17_max_p"] == pytest.approx(0.5)


# -- the results file -----------------------------------------------------------------------


@pytest.mark.parametrize("suffix", [".parquet", ".csv"])
def test_results_round_trip_and_refuse_another_sweep(tmp_path, suffix) -> None:
    sweep = small_sweep([Axis("law.gamma", values=(0.4, 0.8))])
    path = tmp_path / f"results{suffix}"
    store = ResultsStore.open(path, results_metadata(sweep))
    rows = [{"point": 0, "key": "a", "law.gamma": 0.4, "outcome": "monotonic", "reason": None,
             "trials_to_10x": 3, "eq17_max_p": 0.5, "compiled_loop": True},
            {"point": 1, "key": "b", "law.gamma": 0.8, "outcome": "error", "reason": "x, y",
             "trials_to_10x": None, "eq17_max_p": float("nan")}]  # fmt: skip
    for row in rows:
        store.add(dict(row))
    store.flush()
    back = read_results(path)
    assert back.metadata["fingerprint"] == sweep.fingerprint()
    assert back.rows[0] == rows[0]
    assert back.rows[1] == {**rows[1], "eq17_max_p": None, "compiled_loop": None}
    assert ResultsStore.open(path, results_metadata(sweep)).keys == {"a", "b"}
    other = small_sweep(sweep.axes, trials=4)
    with pytest.raises(SweepError) as caught:
        ResultsStore.open(path, results_metadata(other))
    assert str(caught.value) == (
        f"{path} holds the points of another sweep ('small': its experiment differs: trials 3 "
        "here, 4 in this sweep); refusing to mix them: give this sweep another results file"
    )
    finer = small_sweep([Axis("law.gamma", values=(0.4, 0.6, 0.8))])
    assert ResultsStore.open(path, results_metadata(finer)).keys == {"a", "b"}  # same question


def test_a_file_that_is_not_a_sweep_s_is_refused(tmp_path) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    path = tmp_path / "other.parquet"
    pq.write_table(pa.table({"x": [1]}), path)
    with pytest.raises(SweepError) as caught:
        read_results(path)
    assert str(caught.value) == f"{path} is not a sweep's results file (no ilic.sweep metadata)"
    with pytest.raises(SweepError, match=r"results file must end in .parquet or .csv"):
        read_results(tmp_path / "x.json")


# -- maps -----------------------------------------------------------------------------------


def synthetic_results(tmp_path):
    """A 3 x 3 grid whose outcomes and predictions are set by hand."""
    gamma = Axis("law.gamma", values=(0.2, 0.5, 0.8))
    sweep = small_sweep([gamma, Axis("gains.kp", index=0, scale=True, values=(0.5, 1.0, 2.0))])
    store = ResultsStore.open(tmp_path / "map.parquet", results_metadata(sweep))
    outcomes = ["monotonic", "converged_after_growth", "diverged"]
    for point in design(sweep):
        gamma, scale = point.values["law.gamma"], point.values["gains.kp[0] scale"]
        store.add({"point": point.index, "key": point.key, **point.values,
                   "outcome": outcomes[int(round(gamma / 0.3)) - 1 if scale < 2 else 2],
                   "eq17_max_p": abs(1 - gamma) + 0.4,
                   "predicted_factor": 0.7 + gamma * scale / 2})  # fmt: skip
    store.flush()
    return read_results(tmp_path / "map.parquet")


def test_agreement_counts_the_outcomes_on_each_side_of_each_prediction(tmp_path) -> None:
    results = synthetic_results(tmp_path)
    agreed = agreement(results.rows)
    # eq. 17: p = |1 − γ| + 0.4 < 1 for γ = 0.5, 0.8 (6 points: 2 x 2 converged, 2 diverged)
    assert agreed["eq17"]["predicted_yes"] == {"points": 6, "monotonic": 0,
                                               "converged_after_growth": 2, "diverged": 4,
                                               "error": 0}  # fmt: skip
    assert agreed["eq17"]["predicted_no"]["points"] == 3
    # ρ = 0.7 + γ s / 2 <= 1 where γ s <= 0.6: γ = 0.2 (3), (0.5, 0.5), (0.5, 1), (0.8, 0.5)
    assert agreed["monotonic_check"]["predicted_yes"]["points"] == 6
    assert agreed["outcomes"]["points"] == 9


def test_the_map_is_drawn(tmp_path) -> None:
    results = synthetic_results(tmp_path)
    figure = plot_map(results, tmp_path / "map.png", "kp", "gamma")
    assert figure.stat().st_size > 10_000 and figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(SweepError) as caught:
        plot_map(results, tmp_path / "x.png", "nope", "gamma")
    assert str(caught.value) == (f"no axis 'nope' in {results.path}; axes: 'law.gamma', "
                                 "'gains.kp[0] scale'")  # fmt: skip


def test_an_axis_may_not_vary_a_file() -> None:
    with pytest.raises(SweepError) as caught:
        small_sweep([Axis("robot.urdf", values=("other.urdf",))])
    assert str(caught.value) == (
        "<python>: axis 'robot.urdf': robot.urdf names a file, which the workers get as text "
        "once per sweep; sweep robots by robot.name, or run one sweep per file"
    )


def test_a_map_over_a_text_axis_and_a_third_axis_chosen_with_where(tmp_path) -> None:
    sweep = small_sweep([Axis("plant.scenario", values=("ideal", "realistic")),
                         Axis("law.gamma", values=(0.2, 0.6)),
                         Axis("plant.seed", values=(0, 1))])  # fmt: skip
    store = ResultsStore.open(tmp_path / "three.csv", results_metadata(sweep))
    for point in design(sweep):
        store.add({"point": point.index, "key": point.key, **point.values,
                   "outcome": "monotonic", "eq17_max_p": 0.5})  # fmt: skip
    store.flush()
    results = read_results(tmp_path / "three.csv")
    with pytest.raises(SweepError) as caught:
        plot_map(results, tmp_path / "m.png", "scenario", "gamma")
    assert str(caught.value) == ("the rows vary along 'plant.seed' (values 0, 1): choose one "
                                 "with where plant.seed=VALUE")  # fmt: skip
    figure = plot_map(results, tmp_path / "m.png", "scenario", "gamma", where={"seed": "1"})
    assert figure.stat().st_size > 10_000


def test_the_predictions_a_worker_keeps_are_those_it_would_compute() -> None:
    """Points that differ in K_p share eq. 17 (it has no PD gains) but not the monotonic
    check. Each row equals the checks run afresh on its own experiment."""
    from ilic.analysis.eq17 import eq17_gain, eq17_profile
    from ilic.analysis.monotonic import monotonic_convergence

    sweep = small_sweep([Axis("gains.kp", index=0, scale=True, values=(0.5, 2.0)),
                         Axis("law.gamma", values=(0.3, 0.6)),
                         Axis("plant.scenario", values=("ideal", "realistic"))],
                        trials=1, fixed={"law.kind": "model_based"})  # fmt: skip
    for point in design(sweep):
        row = run_in_process(sweep, point)
        experiment = build_experiment(sweep.experiment_at(point.values))
        law = eq17_gain(experiment.law)
        assert row["eq17_max_p"] == eq17_profile(experiment.setup, law).max
        report = monotonic_convergence(experiment.setup, law)
        assert row["predicted_factor"] == pytest.approx(report.worst_factor, rel=1e-12)
        assert row["predicted_frequency_hz"] == report.worst_frequency_hz
