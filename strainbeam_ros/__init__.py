"""strainbeam_ros: a ROS 2 simulation service for very flexible wings (strain-based beam of Su & Cesnik)."""
import os

# The step's dense matrices are at most a few hundred wide: BLAS threads only add overhead and, on a
# shared machine, stalls (an 80 x 80 inverse took 20x longer with two threads under load).  Set before
# numpy or scipy load OpenBLAS; a caller's own setting wins.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

__version__ = "0.1.0"
