"""packscan: inline void-ratio inspection by fringe projection."""
__version__ = "0.1.0"

import os

# Our matrix products are (n, 3) by (3, 3): OpenBLAS's threads only spin-wait on them and
# take the second core from OpenCV's (a one-shot measurement's CPU time fell from about
# 2.2 s to 1.3 s per process here). Read when numpy loads, so set before any import of it.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
