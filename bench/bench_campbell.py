"""Campbell benchmark: ours vs a plain dense scipy.linalg.eig loop, same speeds.

Cases (issue 2): the thesis BHA at 41 speeds (0-200 rpm) with the default
converged mesh, and a 100-element BHA (the thesis BHA meshed with 2 m
elements) at 41 speeds. Both solvers run single-threaded BLAS. The baseline
forms the first-order state matrix at each speed and calls scipy.linalg.eig
(what one writes without exploiting the structure). We report wall times,
the speedup and the largest relative difference of the 10 tracked
frequencies between the two.

Issue 15 adds: the default Campbell analysis of the thesis BHA (what
`make demo` runs: every mode the 1X and 8X lines cross below 200 rpm, on
the mesh those modes converge on; mesh refinement included in the time),
and the unbalance response of the thesis BHA (401 speeds) against a plain
loop of dense complex solves of the full 6-DOF-per-node system.
"""

import time

import numpy as np
import scipy.linalg as sla

from downhole_dynamics.analysis.campbell import campbell
from downhole_dynamics.blas import single_threaded_blas
from downhole_dynamics.bha import thesis_bha
from downhole_dynamics.units import RPM

N_MODES = 10


def dense_loop(model, rpm):
    n = model.n
    M_inv = np.linalg.inv(model.M)
    G = model.gyroscopic_matrix()
    out = []
    for speed in rpm:
        omega = max(speed * RPM, 1e-3)
        A = np.block([[np.zeros((n, n)), np.eye(n)], [-M_inv @ model.K, -M_inv @ (model.C + omega * G)]])
        lam = sla.eigvals(A)
        lam = lam[lam.imag > 1e-7 * np.abs(lam)]
        out.append(np.sort(lam.imag)[:N_MODES] / (2 * np.pi))
    return np.array(out)


def case(bha, rpm, max_element_length):
    start = time.perf_counter()
    result = campbell(bha, rpm, N_MODES, max_element_length=max_element_length)
    ours = time.perf_counter() - start
    model = result.model
    with single_threaded_blas():
        start = time.perf_counter()
        baseline_f = dense_loop(model, rpm)
        baseline = time.perf_counter() - start
    ours_sorted = np.sort(result.frequency_hz, axis=1)
    deviation = float(np.max(np.abs(ours_sorted - baseline_f) / baseline_f))
    return {
        "elements": int(model.info["n_elements"]), "coordinates": int(model.n), "speeds": int(rpm.size),
        "ours_s": ours, "baseline_dense_eig_s": baseline, "speedup": baseline / ours,
        "max_relative_frequency_difference": deviation, "solver": result.info["method"],
    }


def default_case(bha, rpm):
    start, cpu = time.perf_counter(), time.process_time()
    result = campbell(bha, rpm, progress=False)
    crossings = len(result.critical_speeds())
    return {"modes": int(result.n_modes), "elements": int(result.info["n_elements"]),
            "excitations": list(result.excitations), "critical_speeds": crossings,
            "missed_crossings": int(result.info["missed_crossings"]),
            "seconds": time.perf_counter() - start, "cpu_seconds": time.process_time() - cpu}


def unbalance_case(bha):
    from downhole_dynamics.analysis.unbalance_response import unbalance_force, unbalance_response
    rpm = np.linspace(0, 200, 401)
    start = time.perf_counter()
    result = unbalance_response(bha, rpm, max_element_length=2.0)
    ours = time.perf_counter() - start
    model = result.model
    G = model.gyroscopic_matrix()
    with single_threaded_blas():
        start = time.perf_counter()
        nodes = [model.phys_dof(model.node_of(n), 1) for n in result.nodes]
        baseline_y = []
        for speed in rpm:
            w = speed * RPM
            A = model.K - w**2 * model.M + 1j * w * (model.C + w * G)
            f = model.to_generalized(unbalance_force(model, bha.imbalances, w))
            u = model.to_physical(np.linalg.solve(A, f)) if w > 0 else np.zeros(model.n_phys)
            baseline_y.append(u[nodes])
        baseline = time.perf_counter() - start
    baseline_y = np.array(baseline_y)
    scale = np.abs(baseline_y).max()
    return {"elements": int(model.info["n_elements"]), "speeds": int(rpm.size), "ours_s": ours,
            "baseline_full_solve_s": baseline, "speedup": baseline / ours,
            "max_difference_relative_to_peak": float(np.abs(result.y - baseline_y).max() / scale)}


def run():
    rpm = np.linspace(0, 200, 41)
    bha = thesis_bha()
    thesis = case(bha, rpm, None)   # default: mesh refined until converged (included in the time)
    hundred = case(bha, rpm, 2.0)   # 200 m / 2 m = 100 elements
    return {"thesis_bha_41_speeds": thesis, "bha_100_elements_41_speeds": hundred,
            "thesis_bha_default_every_crossing": default_case(bha, rpm),
            "thesis_unbalance_response_401_speeds": unbalance_case(bha),
            "goal": "thesis Campbell < 1 s; 100-element case well under 10 s; the default (every crossing) < 20 s"}


if __name__ == "__main__":
    import json
    print(json.dumps(run(), indent=2))
