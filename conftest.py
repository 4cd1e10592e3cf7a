"""pytest set-up for the whole repository (tests and `pytest --nbval chapters/...` alike): one BLAS
thread, set before NumPy loads, as book/execute.py runs the notebooks.

On these 2-core machines, OpenBLAS's threads made the learning loop 3-5x slower (small matrices,
many calls), and the notebooks' subprocesses inherit the setting."""
import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
