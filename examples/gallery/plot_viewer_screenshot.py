"""
The viewer: trials in the browser
=================================

``ilic reproduce`` and ``ilic run`` write ``trials.html``: every trial of a history in one
offline page — the arm in Meshcat, the surface, the signals under it, a trial picker, the
first and last trial side by side. Here the Panda table task is learned for 10 trials, its
page written and opened in headless Chromium (Debian's ``chromium``) with trial 0 and the last
trial side by side, paused in contact; the screenshot is what a user sees.
"""

import tempfile
from pathlib import Path

import matplotlib.pyplot as plt

from ilic import viz
from ilic.experiments import panda_table
from ilic.learning import learn, new_history
from ilic.viz.chromium import Chromium, save_png

experiment = panda_table()
history = new_history(experiment.setup, experiment.law, experiment.ideal())
history = learn(experiment.setup, experiment.law, 10, history=history, progress=False)
folder = Path(tempfile.mkdtemp())
page = viz.animate(history).save_html(folder / "trials.html")
print(f"{page.name}: {page.stat().st_size / 1e6:.2f} MB, {len(history)} trials")

with Chromium(width=1200, height=800) as browser:
    browser.load(page.as_uri() + "#mode=pair&t=1.5&axis=z")
    browser.frames(4)
    if browser.errors:
        raise RuntimeError(f"the page raised {browser.errors[0]}")
    shot = save_png(browser.screenshot_png(), folder / "viewer.png")

figure, axis = plt.subplots(figsize=(12, 8))
axis.imshow(plt.imread(shot))
axis.set_axis_off()
figure.tight_layout()
