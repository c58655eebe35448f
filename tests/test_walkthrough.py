"""The user guide's walk-through (docs/guide/your_arm.md), run as written: simulate →
learn-step → simulate for three
trials on the bundled Panda table task, in a fresh folder; the measured impedance error the
learner sees falls on every axis, and the logs are the simulator's own trials."""

from __future__ import annotations

import json
import shlex
from pathlib import Path

import numpy as np

from ilic.cli.main import main

PAGE = Path(__file__).resolve().parents[1] / "docs" / "guide" / "your_arm.md"


def walkthrough() -> list[list[str]]:
    text = PAGE.read_text().split("<!-- walkthrough: begin -->", 1)[1]
    block = text.split("<!-- walkthrough: end -->", 1)[0]
    lines = block.split("```bash\n", 1)[1].split("```", 1)[0].strip().splitlines()
    return [shlex.split(line) for line in lines]


def test_the_guides_walkthrough_runs_as_written(tmp_path, monkeypatch, capsys) -> None:
    monkeypatch.chdir(tmp_path)
    commands = walkthrough()
    assert [c[1] for c in commands].count("simulate") == 3
    assert [c[1] for c in commands].count("learn-step") == 3
    for command in commands:
        assert command[0] == "ilic"
        assert main(command[1:]) == 0, command
    capsys.readouterr()
    assert main(["learn-status", "learner.npz", "--json"]) == 0
    sup_w = np.array(json.loads(capsys.readouterr().out)["sup_w"])
    assert sup_w.shape == (3, 3)
    assert np.all(sup_w[-1] < 0.5 * sup_w[0])  # [N] on x, y and z
    for k in range(3):
        assert (tmp_path / f"trial{k}.csv").is_file()
        assert (tmp_path / f"feedforward{k + 1}.csv").is_file()
    header = (tmp_path / "trial0.csv").read_text().splitlines()[0]
    assert header.startswith("time,q_panda_joint1,") and ",F_x,F_y,F_z,m_panda_joint1," in header
