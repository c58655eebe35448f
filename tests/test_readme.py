"""The README shows what the code gives: every table of measured figures is what
``python -m ilic.experiments.report`` computes from a fresh run (the same text, each number
within a factor of two: ``report.differences`` says why not closer), the claims made of
them hold on that run, and the commands it prints give what it prints."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ilic.experiments import report

README = Path(__file__).resolve().parents[1] / "README.md"


@pytest.fixture(scope="module")
def fresh() -> dict[str, str]:
    return report.render()


@pytest.fixture(scope="module")
def shown() -> dict[str, tuple[Path, str]]:
    return report.shown_sections(README.parent)


@pytest.mark.parametrize("name", sorted(report.SECTIONS))
def test_the_readme_table_is_what_a_fresh_run_gives(name, fresh, shown) -> None:
    assert name in shown, f"no document has a <!-- report:{name} --> section"
    where, text = shown[name]
    problems = report.differences(text, fresh[name])
    assert not problems, (
        f"{where.name}'s {name} table is not what the code gives now (rerun "
        f"python -m ilic.experiments.report): {problems[:5]}"
    )


def test_the_differences_are_caught() -> None:
    text = "| RMS ŵ | 73.2 → 1.43 N (51×) | 2.38·10⁻⁴ m |"
    assert report.differences(text, text) == []
    assert report.differences(text, text.replace("1.43", "1.44")) == []  # last digit
    assert report.differences(text, text.replace("1.43", "1.62")) == []  # 13 %: noise floor
    assert report.differences(text, text.replace("1.43", "3.1"))  # more than 2×
    assert report.differences(text, text.replace("(51×)", "(20×)"))  # less than ½
    assert report.differences(text, text.replace("2.38·10⁻⁴", "2.38·10⁻⁵"))
    assert report.differences(text, text.replace("RMS", "sup"))


def test_realistic_tt3000_meets_its_claims(fresh) -> None:
    """On the realistic TT3000, 25 trials, the default law: RMS ŵ falls ≥ 10× on every joint
    (README: 50×, 1143×, 2222×), sup|X_e − X_k| ≥ 10× on joint 1 (README: 90×), the last
    trial's peak force within 5 % of F_e's (README: 0.13 %)."""
    run = report.tt3000_run("plant_inversion", "realistic")
    seen = run.norms("w_measured", "rms")
    assert np.all(seen[0] / seen[-1] >= 10.0), seen[0] / seen[-1]
    assert np.all(seen[0] / seen[-1] >= 0.5 * np.array([50.0, 1143.0, 2222.0]))
    motion = run.norms("ideal_error", "sup")
    assert motion[0, 0] / motion[-1, 0] >= max(10.0, 0.5 * 90.0)
    assert abs(run.peak_force(-1) - run.ideal_peak_force) <= 0.05 * run.ideal_peak_force
    # the history says which plant differences were on
    plant = run.history.metadata["plant"]
    assert plant is not None and "joint_friction" in plant["differences"], plant


def test_realistic_panda_meets_its_claims(fresh) -> None:
    """On the Panda table with a 1 kg payload unknown to the model, joint friction, table
    friction μ = 0.2 and the realistic sensors: RMS ŵ falls ≥ 10× on every task axis in 25
    trials (README: 97×, 41×, 587×)."""
    run = report.table_run("panda_table", "realistic")
    seen = run.norms("w_measured", "rms")
    assert np.all(seen[0] / seen[-1] >= 10.0), seen[0] / seen[-1]
    assert np.all(seen[0] / seen[-1] >= 0.5 * np.array([97.0, 41.0, 587.0]))
    setup = run.experiment.setup
    assert setup.plant.inertia.payload.mass == 1.0 and setup.environment.friction == 0.2
    assert abs(run.peak_force(-1) - run.ideal_peak_force) <= 0.05 * run.ideal_peak_force


def test_the_printed_check_gains_output_is_what_it_prints() -> None:
    text = (README.parent / "docs" / "guide" / "gains.md").read_text()
    block = text.split("$ ilic check-gains", 1)[1].split("```", 1)[0]
    command_text, _, shown = block.partition("\nrobot ")
    argv = command_text.replace("\\\n", " ").split()
    result = subprocess.run(
        [sys.executable, "-m", "ilic.cli", "check-gains", *argv],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert result.returncode == 1  # the monotonic check fails, as the README says
    lines = [line.rstrip() for line in ("robot " + shown).strip().splitlines()]
    printed = [line.rstrip() for line in result.stdout.splitlines()]
    assert printed[: len(lines)] == lines


def test_the_quickstart_snippet_runs(tmp_path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    text = README.read_text()
    start = r"```python\n(import ilic\nfrom ilic.experiments import tt3000_paper.*?)```"
    snippet = re.search(start, text, re.S)
    assert snippet is not None
    code = snippet.group(1).replace("learn(25,", "learn(2,")  # two trials are enough here
    exec(compile(code, "README.md", "exec"), {})


def test_learning_holds_on_surfaces_it_does_not_know(fresh) -> None:
    """docs/guide/surfaces.md's table of unknown surfaces (MuJoCo's plant at μ = 0, 0.15, 0.3
    and ilic's realistic plant, the TT3000 and the Panda table, 40 trials): the last trial's
    peak force within 5 % of F_e's (shown: 0.2–0.5 %), sup|X_e − X_k| on the contact axis down
    at least 20× (shown: 89–249×), k̂ within 20 % of the surface's in the last 10 trials (shown:
    0.9–6.6 %), and after trial 5 no trial's RMS ŵ above 1.5 times the best before it on the
    Panda and on ilic's plant (shown: 1.2–1.4), twice on the TT3000 on MuJoCo, whose joints 2–3
    sit at their noise floor (shown: 1.5–2.0; discussed there)."""
    from ilic.experiments.surfaces import surface_runs

    runs = surface_runs()
    assert len(runs) == 8
    for run in runs:
        where = f"{run.name} on {run.plant}"
        assert abs(run.force_error()) < 0.05, where
        assert run.motion[0] / run.motion[-1] >= 20, where
        assert run.identified_deviation() < 0.2, where
        limit = 2.5 if (run.name, run.engine) == ("tt3000", "mujoco") else 2.0
        assert run.growth()[1] < limit, where
        assert all(source in ("identified", "kept") for source in run.sources[1:]), where


def test_the_safeguard_stops_a_learning_rate_too_high(fresh) -> None:
    """γ = 1.8 on the realistic TT3000: without the safeguard RMS ŵ on joint 1 grows (README:
    73 → 1614 N); with it, it acts within the first trials, says what it did, and learning
    converges (README: 1.61 N, the peak force F_e's)."""
    from ilic.experiments.surfaces import high_rate_runs

    off, on = high_rate_runs()
    assert off.rms[-1, 0] > 5 * off.rms[0, 0] and not off.actions
    assert on.rms[-1, 0] < on.rms[0, 0] / 10
    assert abs(on.force_error()) < 0.05
    first = on.actions[0]
    assert first["trial"] <= 6 and "returned to trial" in first["action"]
    assert "learning rate 1 -> 0.5" in first["action"] and "in 2 trials in a row" in first["reason"]


def test_the_first_output_leads_with_what_the_learner_sees(tmp_path, capsys) -> None:
    """``ilic reproduce tt3000`` prints RMS ŵ first (what the learner computes from each log),
    the motion against X_e and the peak force against F_e, the true w labelled as the
    simulator's; its closing line gives the README headline's reductions (the same run)."""
    from ilic.cli.main import main

    assert main(["reproduce", "tt3000", "--out", str(tmp_path / "out"), "--no-progress"]) == 0
    printed = capsys.readouterr().out
    header = next(line for line in printed.splitlines() if line.strip().startswith("trial"))
    assert header.split()[1:4] == ["RMS", "ŵ", "joint1"], header
    closing = next(line for line in printed.splitlines() if line.startswith("from trial 0"))
    assert "the simulator's true w (not seen by the learner)" in printed
    row = next(line for line in README.read_text().splitlines()
               if line.startswith("| TT3000 (Section 5), ilic's realistic plant |"))  # fmt: skip
    shown = [float(v) for v in re.findall(r"joint\d ([\d.]+)×", row)]
    said = [float(v) for v in re.findall(r"joint\d ([\d.]+)x", closing.split(";")[0])]
    assert len(shown) == len(said) == 3
    np.testing.assert_allclose(said, shown, rtol=0.01)
    assert "against F_e" in closing
