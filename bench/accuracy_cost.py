"""What the accuracy checks of issue 26 cost on bench/benchmark.py's thesis cases (and a
single loop), interleaved in one process: the simulator as it is vs the same with the checks
patched out (as before issue 26: the default route's W, Φ only, no screen, no check_run).
One thread; medians of N pairs.

    python bench/accuracy_cost.py [N]
"""
import os
for v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[v] = "1"
import sys
import time
from pathlib import Path
sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import numpy as np
import benchmark
from pipeline.control import accuracy, simulate
from pipeline.control.simulate import simulate_switched, simulate_linear

real_piece, real_check, real_assess = accuracy.EnergyRoute.piece, accuracy.check_run, accuracy.assess_energy
class _N: route = "vanloan"
_NONE = _N()
def bare_piece(self, A, Q, tau, x):
    W, Phi = self.energy(A, Q, tau)
    return float(x @ W @ x), Phi @ x, _NONE
def bare_assess(A, Q, tau, x0, W, Phi, *a, **k):
    return float(x0 @ W @ x0), Phi @ x0, accuracy.Accuracy(0, 0, "vanloan", "screen")
def patch(on):
    accuracy.EnergyRoute.piece = real_piece if on else bare_piece
    accuracy.check_run = real_check if on else (lambda run: None)
    accuracy.assess_energy = real_assess if on else bare_assess
N = int(sys.argv[1]) if len(sys.argv) > 1 else 100
cases = [(c.key, simulate_switched, c.args()) for c in benchmark.cases()]
c0 = benchmark.cases()[0]
cases.append(("ch4 single A1", simulate_linear, (c0.A1, c0.C, c0.x0, 10.0)))
cases.append(("ch4 single A2", simulate_linear, (c0.A2, c0.C, c0.x0, 10.0)))
for key, f, args in cases:
    ts = {True: [], False: []}
    for on in (True, False):
        patch(on); f(*args)
    for i in range(N):
        for on in ((True, False) if i % 2 else (False, True)):
            patch(on)
            t = time.perf_counter(); f(*args); ts[on].append(time.perf_counter() - t)
    patch(True)
    a, b = np.median(ts[True]), np.median(ts[False])
    print(f"{key:14s} with checks {a*1e3:7.3f} ms  without {b*1e3:7.3f} ms  ratio {a/b:.3f}")
