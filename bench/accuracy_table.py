"""Print the accuracy table of issue 26: each stored case's true relative error of J (against
its 50-digit reference), the simulator's estimate, route and flag.

    python bench/accuracy_table.py
"""
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from pipeline.control import accuracy  # noqa: E402
from pipeline.control.simulate import output_energy_matrix, simulate_linear  # noqa: E402

D = np.load(Path(__file__).resolve().parents[1] / "tests" / "data" / "accuracy_cases.npz")
print(f"{'case':28s} {'default':>9s} {'true':>9s} {'estimate':>9s} route    flagged")
for i, name in enumerate(D["name"]):
    n = int(D["n"][i])
    A, C, x0, T = D["A"][i][:n, :n], D["C"][i][:n][None, :], D["x0"][i][:n], float(D["T"][i])
    run = simulate_linear(A, C, x0, T, label=str(name))
    W, _ = output_energy_matrix(A, C.T @ C, T)
    e0 = abs(float(x0 @ W @ x0) / D["J_ref"][i] - 1)
    a = run.accuracy
    print(f"{name!s:28s} {e0:9.1e} {abs(run.J / D['J_ref'][i] - 1):9.1e} "
          f"{a.rel_error_estimate:9.1e} {a.route:8s} {'yes' if a.flagged else ''}")
