"""mps_petsc.launch: one thread per MPI rank unless the user chose otherwise."""

import subprocess
import sys

from mps_petsc import launch


def test_unset_thread_counts_become_one_and_set_ones_are_kept():
    env = {"OPENBLAS_NUM_THREADS": "4"}
    launch.one_thread_per_rank(env)
    assert env == {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "4"}


def test_python_m_mps_petsc_sets_them_before_numpy_loads():
    """The variables are in place before numpy (OpenBLAS) is imported: a program run the way
    ``python -m mps_petsc`` starts sees them, and numpy not yet loaded."""
    code = ("import os, sys; from mps_petsc import launch; launch.one_thread_per_rank(); "
            "print(os.environ['OMP_NUM_THREADS'], 'numpy' in sys.modules)")
    env = {k: v for k, v in __import__("os").environ.items()
           if k not in launch.THREAD_VARIABLES}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env=env, check=True).stdout.split()
    assert out == ["1", "False"]
