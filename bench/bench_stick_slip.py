"""Benchmark: a 60 s stick-slip run of the 2-DOF PDC model, and the map's process scaling.

* ``ours``: the Drake diagram (TopDrive + AxialTorsionalString + PdcBit with
  its bottom-hole profile and exact stick/bounce events), RK3 with error
  control at the scenario's accuracy, from steady drilling at 0.8 x speed.
* ``ours_thesis_friction``: the same with the thesis's tanh friction law
  (smooth through zero speed), the law the baseline uses.
* ``ours_thesis_friction_loose``: that at accuracy 1e-4, near the baseline's
  tolerances (rtol 1e-3, atol 1e-4).
* ``baseline_scipy``: a plain port of the thesis code's scheme
  (FEM_Drillstring.m, digest §3.6.3-3.6.4): ``solve_ivp(RK45, rtol 1e-3,
  atol 1e-4)`` restarted on every 2.5 ms output interval; the delay found by
  a backward linear search of the stored output grid for phi(t) - 2 pi / n,
  with the thesis's midpoint value of x in the bracketing interval and the
  current angle written into the history from inside the RHS; tanh friction,
  forces zero whenever d <= 0. Same string, top drive and bit parameters.
* ``fused_thesis_friction``: ``ours_thesis_friction`` on the fused system
  (``build_axial_torsional(fused=True)``: one LeafSystem, one Python callback per
  evaluation; the same steps and events, so the ratio is the cost per step alone).
* ``side_by_side``: the port and the fused system at accuracy 1e-4, 1e-3 and 1e-2, run in
  turn ``BENCH_STICK_SLIP_PAIRS`` times (default 3) in this process, so the machine's
  load hits all alike; CPU time ratios (port / ours) per round and their minimum and
  median, and each run's real-time factor (simulated s per wall s, and per CPU s: on this
  shared 2-core machine a run's wall time is up to twice its CPU time). At 1e-2 the steps are
  bounded by the scenario's 5 ms max step and the event hints more than by error control, and
  events are isolated to 1e-4 s; its accuracy figures (``accuracy``) stay better than the
  port's on every count.
* ``accuracy``: against a reference (fused, RK5 at accuracy 1e-10, to 2.3 s): the error of
  the first lift-off time (the first event; the port's from linear interpolation of d on
  its 2.5 ms grid) and the largest bit-speed error on [0, 2] s (the smooth approach to it,
  where only the delay and the integration act), for the port and for ours at each
  accuracy; and each run's SSI against ``ours_thesis_friction`` (statistics of a
  chaotic run: tight runs differ by ~0.05 among themselves).
* ``map_scaling``: wall time of a 4-cell map on 1 and on 2 worker processes.

Run: ``python bench/run.py --only stick_slip`` (``BENCH_STICK_SLIP_T`` shortens the run).
"""

from __future__ import annotations

import dataclasses
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from downhole_dynamics.analysis.drilling_metrics import drilling_metrics, stick_slip_severity  # noqa: E402
from downhole_dynamics.analysis.stick_slip_map import stick_slip_map  # noqa: E402
from downhole_dynamics.diagrams.axial_torsional import build_axial_torsional, load_scenario, run_axial_torsional  # noqa: E402
from downhole_dynamics.bit_rock import StribeckFriction  # noqa: E402

T_FINAL = float(os.environ.get("BENCH_STICK_SLIP_T", 60.0))
RPM, WOB = 40.0, 100e3


def scenario(regularization="sign"):
    s = load_scenario(bit="pdc", study=True).with_changes(rpm=RPM, wob=WOB)
    friction = dataclasses.replace(s.bit.friction, regularization=regularization)
    return s.with_changes(bit=dataclasses.replace(s.bit, friction=friction))


FUSED_ACCURACIES = {"fused_1e-4": 1e-4, "fused_1e-3": 1e-3, "fused_1e-2": 1e-2}   # the side-by-side settings
REFERENCE_T, SMOOTH_T = 2.3, 2.0      # the reference run's length; the window before the first event


def run_ours(s, fused: bool = False, t_final: float | None = None, **options) -> dict:
    t_final = T_FINAL if t_final is None else t_final
    cpu = time.process_time()
    res = run_axial_torsional(s, t_final, progress=False, log_period=2.5e-3, fused=fused, **options)
    cpu = time.process_time() - cpu
    metrics = drilling_metrics(res, s.bit.radius, t_start=t_final / 2)
    stats = res.stats
    lift_offs = [e.t for e in res.events if (e.contact, e.to_mode) == ("bit", "off_bottom")]
    return {"wall_time_s": stats["wall_time_s"], "cpu_time_s": cpu, "real_time_factor": t_final / stats["wall_time_s"],
            "real_time_factor_cpu": t_final / cpu,
            "derivative_evaluations": stats["derivative_evaluations"],
            "steps": stats["steps"], "events": stats["events"], "accuracy": s.accuracy, "fused": fused,
            "ssi": metrics.ssi, "stick_fraction": metrics.stick_fraction,
            "bounce_fraction": metrics.bounce_fraction, "rop_m_per_h": metrics.rop_m_per_h,
            "first_lift_off_s": lift_offs[0] if lift_offs else math.nan,
            "_speed": (res.t, res["bit_state.phidot"])}


def run_thesis_port(s) -> dict:
    """The thesis scheme, written plainly (see module docstring)."""
    from scipy.integrate import solve_ivp
    bit, string, top = s.bit, s.string, s.top_drive
    n = bit.blades
    omega, k, c_g = top.speed, top.pipe_stiffness, top.pipe_damping
    M, J, c_a, c_m, W0 = string.axial_mass, string.spin_inertia, string.axial_damping, string.spin_damping, top.hook_load
    friction = StribeckFriction(**{**dataclasses.asdict(bit.friction), "regularization": "tanh"})
    model = build_axial_torsional(s)
    steady = model.steady_state()
    dt = 2.5e-3
    steps = int(round(T_FINAL / dt))
    t_grid = np.arange(steps + 1) * dt
    x_hist = np.zeros(steps + 2)
    phi_hist = np.zeros(steps + 2)
    v0 = steady["rop"]
    calls = [0]
    loc = [0]

    def delayed_position(phi_now):
        """Thesis: search the stored grid backwards for phi(t) - 2 pi / n."""
        target = phi_now - 2 * math.pi / n
        if target < 0:                  # before t = 0: the steady past the Drake run starts from
            return v0 * target / omega
        i = loc[0]
        phi_hist[i + 1] = phi_now      # the thesis writes the current angle from the RHS
        xtni = rhs.last_xtni
        for jj in range(i, 0, -1):
            if target == phi_hist[jj]:
                xtni = x_hist[jj]
                break
            if target == phi_hist[jj - 1]:
                xtni = x_hist[jj - 1]
                break
            if phi_hist[jj - 1] < target < phi_hist[jj]:
                xtni = 0.5 * (x_hist[jj] + x_hist[jj - 1])     # midpoint, as the thesis
                break
        rhs.last_xtni = xtni           # stale value kept if no bracket is found (thesis)
        return xtni

    def rhs(t, y):
        calls[0] += 1
        x, phi, xdot, phidot = y
        xtni = delayed_position(phi)
        d = n * (x - xtni)
        if d <= 0 or (x < 0 and xtni < 0):
            wob = tob = 0.0
        else:
            wob = bit.cutting_force_per_depth * d + bit.wear_flat_force
            tob = bit.cutting_torque_per_depth * d + bit.wear_flat_torque_per_mu * friction.coefficient(phidot)
        drive = k * (omega * t + steady["windup"] - phi) - c_g * phidot
        return [xdot, phidot, (W0 - wob - c_a * xdot) / M, (drive - tob - c_m * phidot) / J]
    rhs.last_xtni = 0.0

    def depth_at_grid(i):
        """d at grid point i + 1 (after the interval), for the lift-off time only: the same
        search, with the port's state (stale delay, current angle) left as it was."""
        kept, kept_angle = rhs.last_xtni, phi_hist[i + 1]
        d = n * (x_hist[i + 1] - delayed_position(phi_hist[i + 1]))
        rhs.last_xtni, phi_hist[i + 1] = kept, kept_angle
        return d

    y = np.array([0.0, 0.0, v0, s.speed_ratio * omega])
    speeds = np.empty(steps + 1)
    speeds[0] = y[3]
    lift_off, depth_before = math.nan, None
    cpu = time.process_time()
    start = time.perf_counter()
    for i in range(steps):
        loc[0] = i
        sol = solve_ivp(rhs, (t_grid[i], t_grid[i + 1]), y, method="RK45", rtol=1e-3, atol=1e-4)
        y = sol.y[:, -1]
        x_hist[i + 1], phi_hist[i + 1] = y[0], y[1]
        speeds[i + 1] = y[3]
        if math.isnan(lift_off) and t_grid[i + 1] <= REFERENCE_T:
            depth = depth_at_grid(i)
            if depth_before is not None and depth_before > 0 >= depth:
                lift_off = t_grid[i] + dt * depth_before / (depth_before - depth)
            depth_before = depth
    wall = time.perf_counter() - start
    cpu = time.process_time() - cpu
    half = t_grid >= T_FINAL / 2
    return {"wall_time_s": wall, "cpu_time_s": cpu, "real_time_factor": T_FINAL / wall,
            "real_time_factor_cpu": T_FINAL / cpu,
            "derivative_evaluations": calls[0], "intervals": steps,
            "ssi": stick_slip_severity(t_grid[half], speeds[half]), "first_lift_off_s": lift_off,
            "_speed": (t_grid, speeds)}


def reference_run() -> dict:
    """The accuracy reference: the fused system, RK5 at accuracy 1e-10, to REFERENCE_T."""
    ref = run_ours(scenario("tanh").with_changes(accuracy=1e-10), fused=True, t_final=REFERENCE_T,
                   integrator="runge_kutta5")
    return ref


def accuracy_against(reference: dict, run: dict, statistics: dict) -> dict:
    """First lift-off time error, largest bit-speed error on [0, SMOOTH_T], SSI difference."""
    grid = np.linspace(0.0, SMOOTH_T, 801)
    t_ref, w_ref = reference["_speed"]
    t_run, w_run = run["_speed"]
    return {"first_lift_off_error_s": abs(run["first_lift_off_s"] - reference["first_lift_off_s"]),
            "speed_error_before_first_event_rad_s": float(np.max(np.abs(np.interp(grid, t_run, w_run)
                                                                        - np.interp(grid, t_ref, w_ref)))),
            "ssi_difference": abs(run["ssi"] - statistics["ssi"])}


def side_by_side(pairs: int) -> dict:
    """The port and the fused system at accuracy 1e-4, 1e-3 and 1e-2, in turn, ``pairs`` rounds."""
    rounds = []
    for _ in range(pairs):
        one = {"port": run_thesis_port(scenario("tanh"))}
        for name, accuracy in FUSED_ACCURACIES.items():
            one[name] = run_ours(scenario("tanh").with_changes(accuracy=accuracy), fused=True)
        rounds.append(one)
    out = {"rounds": [{name: _public(r) for name, r in one.items()} for one in rounds]}
    for name in FUSED_ACCURACIES:
        ratios = [one["port"]["cpu_time_s"] / one[name]["cpu_time_s"] for one in rounds]
        out[f"speedup_{name}_cpu"] = {"per_round": ratios, "min": min(ratios), "median": float(np.median(ratios))}
        out[f"real_time_factor_{name}"] = min(one[name]["real_time_factor"] for one in rounds)
        out[f"real_time_factor_cpu_{name}"] = min(one[name]["real_time_factor_cpu"] for one in rounds)
    out["_first"] = rounds[0]
    return out


def _public(result: dict) -> dict:
    return {k: v for k, v in result.items() if not k.startswith("_")}


def map_scaling() -> dict:
    cells = dict(bit="stribeck", rpms=[30.0, 140.0], wobs=[5e3, 50e3], t_final=4.0, progress=False)
    out = {}
    for workers in (1, 2):
        start = time.perf_counter()
        stick_slip_map(workers=workers, **cells)
        out[f"workers_{workers}_wall_s"] = time.perf_counter() - start
    out["speedup"] = out["workers_1_wall_s"] / out["workers_2_wall_s"]
    out["cells"] = 4
    out["cpu_count"] = os.cpu_count()
    return out


def run() -> dict:
    ours = run_ours(scenario("sign"))
    ours_tanh = run_ours(scenario("tanh"))
    fused_tanh = run_ours(scenario("tanh"), fused=True)
    ours_loose = run_ours(scenario("tanh").with_changes(accuracy=1e-4))
    pairs = side_by_side(int(os.environ.get("BENCH_STICK_SLIP_PAIRS", 3)))
    first = pairs.pop("_first")
    baseline = first["port"]
    reference = reference_run()
    runs = {"baseline_scipy": baseline, "ours_thesis_friction": ours_tanh, "fused_thesis_friction": fused_tanh,
            "ours_thesis_friction_loose": ours_loose, **{name: first[name] for name in FUSED_ACCURACIES}}
    accuracy = {name: accuracy_against(reference, run, ours_tanh) for name, run in runs.items()}
    accuracy["reference"] = {"integrator": "runge_kutta5", "accuracy": 1e-10,
                             "first_lift_off_s": reference["first_lift_off_s"]}
    return {
        "case": f"2-DOF PDC, {RPM:g} rpm, W0 = {WOB:g} N, stick-slip study damping, {T_FINAL:g} s",
        "ours": _public(ours), "ours_thesis_friction": _public(ours_tanh),
        "fused_thesis_friction": _public(fused_tanh), "ours_thesis_friction_loose": _public(ours_loose),
        "baseline_scipy": _public(baseline),
        "speedup_vs_baseline": baseline["wall_time_s"] / ours_tanh["wall_time_s"],
        "speedup_vs_baseline_loose": baseline["wall_time_s"] / ours_loose["wall_time_s"],
        "fused_vs_composed_cpu": ours_tanh["cpu_time_s"] / fused_tanh["cpu_time_s"],
        "side_by_side": pairs,
        "accuracy": accuracy,
        "map_scaling": map_scaling(),
    }


if __name__ == "__main__":
    import json
    print(json.dumps(run(), indent=2, default=float))
