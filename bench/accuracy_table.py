"""Print the accuracy table of issue 26: each stored case's true relative error of J (against
its 50-digit reference) on the default route and as reported, the simulator's estimate, the
route and the flag; the same for the state at the horizon.

    python bench/accuracy_table.py
"""
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from pipeline.control import accuracy  # noqa: E402
from pipeline.control.simulate import output_energy_matrix, simulate_linear  # noqa: E402

D = np.load(Path(__file__).resolve().parents[1] / "tests" / "data" / "accuracy_cases.npz")
print(f"| case | J error, default | J error, reported | J estimate | route | flagged "
      f"| x(T) error | x(T) estimate |\n|---|---|---|---|---|---|---|---|")
for i, name in enumerate(D["name"]):
    n = int(D["n"][i])
    A, C, x0, T = D["A"][i][:n, :n], D["C"][i][:n][None, :], D["x0"][i][:n], float(D["T"][i])
    run = simulate_linear(A, C, x0, T, label=str(name))
    W, _ = output_energy_matrix(A, C.T @ C, T)
    e0 = abs(float(x0 @ W @ x0) / D["J_ref"][i] - 1)
    xr = D["xT_ref"][i][:n]
    ex = np.linalg.norm(run.pieces[0].states([T])[0] - xr) / max(np.linalg.norm(xr), 1e-300)
    a = run.accuracy
    print(f"| {name} | {e0:.1e} | {abs(run.J / D['J_ref'][i] - 1):.1e} | "
          f"{a.rel_error_estimate:.1e} | {a.route} | {'yes' if a.flagged else ''} | "
          f"{ex:.1e} | {a.state_error_estimate:.1e} |")
