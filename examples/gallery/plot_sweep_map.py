"""
A sweep map: where learning converges
=====================================

A sweep maps learning over a grid of an experiment's fields — here the PD stiffness of the
TT3000's joint 1 against the learning rate γ of eq. 16's model-based law, 8 trials at each of
16 points on the realistic plant (the bundled ``tt3000_map`` sweep, on a coarser grid) — on Dask workers (``ilic sweep``; docs/sweeps.md). Each
point is classified (converged, stalled, grew, diverged) and the map draws the outcomes with
eq. 17's and the monotonic check's predictions.
"""

import tempfile
from pathlib import Path

import matplotlib.pyplot as plt

from ilic.sweep import bundled_sweep, plot_map, read_results, read_sweep_file, run_sweep

if __name__ == "__main__":  # Dask's workers are spawned processes: they import this script
    folder = Path(tempfile.mkdtemp())
    text = Path(bundled_sweep("tt3000_map")).read_text()
    print(text.split("[set]")[0])  # what the bundled sweep maps, and why
    small = text.replace("count = 8", "count = 4").replace("trials = 20", "trials = 8")
    path = folder / "map.toml"
    path.write_text(small.replace('name = "tt3000_map"', 'name = "gallery_map"'))
    sweep = read_sweep_file(path)
    report = run_sweep(sweep, results=folder / "map.parquet", workers=2, progress=False)
    print(f"{report.ran} points in {report.seconds:.1f} s: {report.outcomes}", report.errors[:1])
    image = plot_map(read_results(folder / "map.parquet"), folder / "map.png")
    figure, axis = plt.subplots(figsize=(8, 6))
    axis.imshow(plt.imread(image))
    axis.set_axis_off()
    figure.tight_layout()
