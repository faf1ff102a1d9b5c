"""benchmarks/machine_ceiling.py: its lattice matrix is the MPS Laplacian's pattern, symmetric
positive definite and split into strips consistently; --quick reports every figure."""

import csv
import subprocess
import sys

import numpy as np
import pytest
import scipy.sparse as sp
from conftest import MPI_ENV, ROOT

sys.path.insert(0, str(ROOT / "benchmarks"))
import machine_ceiling  # noqa: E402

SCRIPT = str(ROOT / "benchmarks" / "machine_ceiling.py")


def _matrix(nx, ny, first, last):
    indptr, cols, vals = machine_ceiling.lattice_csr(nx, ny, first, last)
    return sp.csr_matrix((vals, cols, indptr), shape=(last - first, nx * ny))


def test_lattice_matrix_is_the_mps_laplacian_pattern():
    nx, ny = 9, 7
    a = _matrix(nx, ny, 0, nx * ny).toarray()
    np.testing.assert_array_equal(a, a.T)
    assert np.linalg.eigvalsh(a).min() > 0
    # an interior lattice point: 12 neighbours within re = 2.1 spacings, w = re/r - 1
    interior = 4 * ny + 3
    w = {1: 2.1 - 1, np.sqrt(2): 2.1 / np.sqrt(2) - 1, 2: 2.1 / 2 - 1}
    off = a[interior][np.arange(nx * ny) != interior]
    assert np.count_nonzero(off) == 12
    assert -off.sum() == pytest.approx(4 * sum(w.values()), rel=1e-12)
    assert a[interior, interior] == pytest.approx(-off.sum() * (1 + machine_ceiling.COMPRESS))
    assert a[interior, interior + ny] == pytest.approx(-w[1])  # next column, same row
    # a corner keeps the full diagonal: its missing neighbours are at known zero pressure
    assert a[0, 0] == pytest.approx(a[interior, interior])
    # two strips hold the rows of the whole matrix, columns sorted within each row
    split = 30
    top, bottom = _matrix(nx, ny, 0, split), _matrix(nx, ny, split, nx * ny)
    np.testing.assert_array_equal(sp.vstack([top, bottom]).toarray(), a)
    indptr, cols, _ = machine_ceiling.lattice_csr(nx, ny, split, nx * ny)
    for k in range(len(indptr) - 1):
        assert np.all(np.diff(cols[indptr[k]:indptr[k + 1]]) > 0)


@pytest.mark.mpi
def test_quick_run_reports_every_figure(tmp_path):
    out = tmp_path / "ceiling.csv"
    proc = subprocess.run([sys.executable, SCRIPT, "--quick", "--csv", str(out)],
                          capture_output=True, text=True, timeout=240, env=MPI_ENV, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-2000:]
    rows = {r["figure"]: r for r in csv.DictReader(out.open())}
    assert set(rows) == {"compute", "triad", "matmult"} | {
        f"{pc}_{part}" for pc in ("hypre", "gamg", "icc") for part in ("setup", "solve", "total")}
    for r in rows.values():
        t1, t2 = float(r["1_ranks_ms"]), float(r["2_ranks_ms"])
        assert t1 > 0 and t2 > 0
        assert float(r["speedup_2"]) == pytest.approx(t1 / t2, rel=1e-3)
    assert all(int(n) > 0 for n in rows["hypre_solve"]["its"].split(" / "))
    # one run (--quick): its total is its set-up + solve
    total, parts = rows["gamg_total"], (rows["gamg_setup"], rows["gamg_solve"])
    assert float(total["1_ranks_ms"]) == pytest.approx(
        sum(float(r["1_ranks_ms"]) for r in parts), rel=1e-3)


def test_bad_arguments_exit_2():
    proc = subprocess.run([sys.executable, SCRIPT, "--ranks", "0"], capture_output=True,
                          text=True, timeout=60, env=MPI_ENV, cwd=ROOT)
    assert proc.returncode == 2
    assert "--ranks" in proc.stderr and "Traceback" not in proc.stderr
