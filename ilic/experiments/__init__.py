"""Ready-made experiments: the paper's TT3000 study (Section 5) and others."""

from ilic.experiments.cartesian import panda_table, ur5_table
from ilic.experiments.tt3000 import Experiment, tt3000_paper

__all__ = ["Experiment", "panda_table", "tt3000_paper", "ur5_table"]
