"""Campbell diagram of a BHA: whirl-classified modes against rotary speed,
and the critical speeds where excitation lines (1X, blade pass) cross them.

    python analysis/campbell.py [BHA_FILE] --rpm 0:200:41 --modes 10 --excitation 1,8 --out out/campbell

writes ``campbell.csv`` (rpm, mode, frequency_hz, whirl, log_dec,
damping_ratio), ``critical_speeds.csv`` (excitation, mode, rpm, frequency_hz,
whirl) and ``campbell.png``. Without BHA_FILE it analyses the built-in thesis
BHA. The same analysis from Python::

    from downhole_dynamics.analysis.campbell import campbell
    result = campbell(thesis_bha(), rpm=np.linspace(0, 200, 41), n_modes=10)
    result.plot(); result.critical_speeds([1, 8])

Modes are tracked from speed to speed by the mass-weighted modal assurance
criterion (MAC) with an optimal assignment, so crossing curves keep their
identity. Boundary conditions (``supports``): the stabilizers and the bit
are lateral supports, pinned (default) or springs with the wall stiffness;
``"free"`` is FEM_BHA.m's free-free setting. The drill pipe connects the top
(its torsional spring to the rotary table, axial damping, lumped mass), and
the static axial load (weight, buoyancy, WOB) enters through K_G. The mesh
is refined until the requested modes are converged (``converged_mesh``).
"""

from __future__ import annotations

import csv
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.optimize import brentq, linear_sum_assignment


from downhole_dynamics.analysis._cli import ArgumentParser, CliError, parse_int_list, parse_range, run
from downhole_dynamics.analysis.modal import (WHIRL_LABELS, ModeSet, _DampedModeSolver, _phys_mass_weights, check_stability,
                            mac_matrix, undamped_frequencies)
from downhole_dynamics.bha import BHA, load_bha, thesis_bha
from downhole_dynamics.blas import single_threaded_blas, with_single_threaded_blas
from downhole_dynamics.fem import SUPPORT_OPTIONS, StructuralModel, assemble
from downhole_dynamics.units import RPM
from downhole_dynamics.validation import (ParameterError, check_choice, check_integer, check_nonnegative,
                                          check_positive, check_range)

__all__ = ["campbell", "CampbellResults", "converged_mesh", "main"]

WHIRL_COLORS = {"forward": "tab:blue", "backward": "tab:red", "mixed": "tab:gray", "axial": "tab:green",
                "torsional": "tab:purple"}
CAMPBELL_COLUMNS = ("rpm", "mode", "frequency_hz", "whirl", "log_dec", "damping_ratio")
CRITICAL_COLUMNS = ("excitation", "mode", "rpm", "frequency_hz", "whirl")


@with_single_threaded_blas
def converged_mesh(bha: BHA, n_modes: int = 10, tolerance: float = 1e-3, supports: str = "pinned",
                   mass: str = "consistent", axial_preload: bool = True, start_length: float | None = None):
    """Largest element length at which the lowest ``n_modes`` + 4 undamped
    frequencies change by less than ``tolerance`` (relative) when the elements
    are halved. Returns ``(max_element_length, relative_change)``; the change
    bounds the error of the returned mesh with a wide margin (frequencies of
    cubic elements converge as h^4, so its own error is about change / 15).
    """
    n = n_modes + 4
    h = start_length or min(bha.length / 8.0, min(s.length / s.elements for s in bha.sections))

    def frequencies(length):
        model = assemble(bha, max_element_length=length, supports=supports, mass=mass,
                         axial_preload=axial_preload)
        f = undamped_frequencies(model, n + 8)
        # rigid-body modes (free supports) are numerically ~0: not part of the test
        return f[f > 1e-4 * f.max()][:n]

    coarse = frequencies(h)
    for _ in range(10):
        if bha.length / (h / 2) > 20000:
            raise ParameterError(f"mesh refinement did not converge the lowest {n} frequencies to {tolerance:g} "
                                 f"before 20000 elements; give max_element_length")
        fine = frequencies(h / 2)
        k = min(coarse.size, fine.size)
        change = float(np.max(np.abs(fine[:k] - coarse[:k]) / fine[:k]))
        h /= 2
        if change < tolerance:
            return h, change
        coarse = fine
    raise ParameterError(f"mesh refinement did not converge the lowest {n} frequencies to {tolerance:g}; "
                         f"give max_element_length")


@dataclass
class CampbellResults:
    """Tracked modes over a speed sweep.

    Arrays are (n_speeds, n_modes); ``mode`` j (1-based) is the j-th lowest
    oscillatory mode at the first speed, followed across speeds.
    """

    rpm: np.ndarray
    frequency_hz: np.ndarray
    damping_ratio: np.ndarray
    log_dec: np.ndarray
    whirl: np.ndarray
    model: StructuralModel
    excitations: tuple[int, ...] = (1,)
    info: dict = field(default_factory=dict)
    _solver: object = None
    _shapes: list = field(default_factory=list)

    @property
    def n_modes(self) -> int:
        return self.frequency_hz.shape[1]

    def rows(self):
        for i, rpm in enumerate(self.rpm):
            for j in range(self.n_modes):
                yield dict(rpm=float(rpm), mode=j + 1, frequency_hz=float(self.frequency_hz[i, j]),
                           whirl=str(self.whirl[i, j]), log_dec=float(self.log_dec[i, j]),
                           damping_ratio=float(self.damping_ratio[i, j]))

    # -- critical speeds -----------------------------------------------------
    def critical_speeds(self, excitations=None) -> list[dict]:
        """Speeds where the line f = k * rpm / 60 crosses each mode, refined by root finding."""
        excitations = tuple(excitations or self.excitations)
        cache = self.info.setdefault("_critical_cache", {})
        if excitations not in cache:
            with single_threaded_blas():
                cache[excitations] = self._find_critical_speeds(excitations)
        return [dict(row) for row in cache[excitations]]

    def _find_critical_speeds(self, excitations) -> list[dict]:
        out = []
        for k in excitations:
            for j in range(self.n_modes):
                g = self.frequency_hz[:, j] - k * self.rpm / 60.0
                for i in range(len(self.rpm) - 1):
                    if g[i] == 0.0 and self.rpm[i] > 0:
                        out.append(self._critical_row(k, j, self.rpm[i], self.frequency_hz[i, j], self.whirl[i, j]))
                        continue
                    if g[i] * g[i + 1] < 0:
                        out.append(self._refine_crossing(k, j, i))
            out_sorted = sorted(out, key=lambda r: (r["excitation"], r["rpm"]))
            out = out_sorted
        return out

    def _critical_row(self, k, j, rpm, f, whirl):
        return dict(excitation=int(k), mode=j + 1, rpm=float(rpm), frequency_hz=float(f), whirl=str(whirl))

    def _refine_crossing(self, k, j, i):
        reference = self._shapes[i][:, j]
        weights = np.sqrt(_phys_mass_weights(self.model))
        cache = {}

        def tracked(rpm):
            if rpm not in cache:
                modes = self._solver.solve(rpm * RPM, self.info["candidates"])
                mac = mac_matrix((weights * reference)[:, None], weights[:, None] * modes.shapes)[0]
                best = int(np.argmax(mac))
                cache[rpm] = (modes.frequency_hz[best], modes.whirl[best])
            return cache[rpm]

        def g(rpm):
            return tracked(rpm)[0] - k * rpm / 60.0

        lo, hi = float(self.rpm[i]), float(self.rpm[i + 1])
        try:
            rpm = brentq(g, lo, hi, xtol=1e-9 * max(hi, 1.0), rtol=1e-12)
        except ValueError:  # tracking jumped inside the bracket: fall back to linear interpolation
            g0 = self.frequency_hz[i, j] - k * lo / 60
            g1 = self.frequency_hz[i + 1, j] - k * hi / 60
            rpm = lo + (hi - lo) * g0 / (g0 - g1)
        f, whirl = tracked(rpm) if rpm in cache else (k * rpm / 60.0, self.whirl[i, j])
        return self._critical_row(k, j, rpm, f, whirl)

    # -- output ------------------------------------------------------------------
    def to_csv(self, out_dir) -> tuple[Path, Path]:
        out_dir = Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
        campbell_path = out_dir / "campbell.csv"
        with campbell_path.open("w", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=CAMPBELL_COLUMNS)
            writer.writeheader()
            for row in self.rows():
                writer.writerow({**row, "frequency_hz": f"{row['frequency_hz']:.10g}",
                                 "log_dec": f"{row['log_dec']:.8g}", "damping_ratio": f"{row['damping_ratio']:.8g}"})
        critical_path = out_dir / "critical_speeds.csv"
        with critical_path.open("w", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=CRITICAL_COLUMNS)
            writer.writeheader()
            for row in self.critical_speeds():
                writer.writerow({**row, "rpm": f"{row['rpm']:.8g}", "frequency_hz": f"{row['frequency_hz']:.10g}"})
        return campbell_path, critical_path

    def plot(self, ax=None, excitations=None, show_critical: bool = True):
        """The Campbell diagram: modes coloured by whirl, excitation lines, critical speeds."""
        import matplotlib.pyplot as plt
        from matplotlib.lines import Line2D
        if ax is None:
            _, ax = plt.subplots(figsize=(8, 5.5))
        excitations = tuple(excitations or self.excitations)
        for j in range(self.n_modes):
            f = self.frequency_hz[:, j]
            for i in range(len(self.rpm) - 1):
                kind = self.whirl[i, j]
                # backward curves wider and below, so a forward/backward pair that
                # the (often tiny) gyroscopic split keeps together stays visible
                ax.plot(self.rpm[i:i + 2], f[i:i + 2], color=WHIRL_COLORS[kind],
                        lw=3.2 if kind == "backward" else 1.4, zorder=1 if kind == "backward" else 2)
            if len(self.rpm) == 1:
                ax.plot(self.rpm, f, "o", color=WHIRL_COLORS[self.whirl[0, j]])
        # mode numbers at the right edge, grouped when curves end together
        ends = sorted((self.frequency_hz[-1, j], j + 1) for j in range(self.n_modes))
        groups: list[list] = []
        for f_end, mode in ends:
            if groups and abs(f_end - groups[-1][0]) < 0.01 * (ends[-1][0] or 1.0):
                groups[-1][1].append(mode)
            else:
                groups.append([f_end, [mode]])
        for f_end, modes in groups:
            ax.annotate(",".join(map(str, modes)), (self.rpm[-1], f_end), fontsize=7, xytext=(3, 0),
                        textcoords="offset points", va="center")
        f_top = np.nanmax(self.frequency_hz) * 1.1
        for k in excitations:
            rpm_line = np.array([self.rpm[0], min(self.rpm[-1], f_top * 60 / k)])
            ax.plot(rpm_line, k * rpm_line / 60, "k--", lw=0.9)
            ax.annotate(f"{k}X", (rpm_line[-1], k * rpm_line[-1] / 60), fontsize=8, xytext=(2, 2),
                        textcoords="offset points")
        if show_critical:
            crit = self.critical_speeds(excitations)
            if crit:
                ax.plot([c["rpm"] for c in crit], [c["frequency_hz"] for c in crit], "o", mfc="none", mec="k",
                        ms=6, label="critical speed")
        handles = [Line2D([], [], color=WHIRL_COLORS[w], lw=2, label=w) for w in WHIRL_LABELS
                   if np.any(self.whirl == w)]
        handles.append(Line2D([], [], color="k", ls="--", label="excitation kX"))
        if show_critical:
            handles.append(Line2D([], [], marker="o", ls="", mfc="none", mec="k", label="critical speed"))
        ax.legend(handles=handles, fontsize=8, loc="lower right", framealpha=0.9)
        ax.set_xlim(self.rpm[0], self.rpm[-1] if self.rpm[-1] > self.rpm[0] else self.rpm[0] + 1)
        ax.set_ylim(0, f_top)
        ax.set_xlabel("rotary speed (rpm)")
        ax.set_ylabel("damped natural frequency (Hz)")
        name = self.model.bha.name if self.model.bha is not None else "model"
        ax.set_title(f"Campbell diagram: {name} ({self.info.get('supports', '')} supports)", fontsize=10)
        ax.grid(alpha=0.3)
        return ax


def _model_for(bha: BHA, n_modes, supports, mass, axial_preload, max_element_length):
    info = {}
    if max_element_length is None:
        max_element_length, change = converged_mesh(bha, n_modes, supports=supports, mass=mass,
                                                    axial_preload=axial_preload)
        info["mesh_convergence_change"] = change
    model = assemble(bha, max_element_length=max_element_length, supports=supports, mass=mass,
                     axial_preload=axial_preload)
    info["max_element_length_m"] = max_element_length
    return model, info


@with_single_threaded_blas
def campbell(model: StructuralModel | BHA, rpm=None, n_modes: int = 10, excitations=None, *,
             supports: str = "pinned", mass: str = "consistent", axial_preload: bool = True,
             max_element_length: float | None = None, method: str = "auto",
             progress: bool | None = None) -> CampbellResults:
    """Campbell analysis of a BHA (or an assembled model) over ``rpm``.

    Given a :class:`BHA`, it is assembled with ``supports``, ``mass`` and
    ``axial_preload`` on a mesh refined until the modes converge (or with
    ``max_element_length``). ``excitations`` defaults to 1X and the bit's
    blade count.
    """
    rpm = np.linspace(0.0, 200.0, 41) if rpm is None else np.asarray(rpm, float)
    n_modes = check_integer("n_modes", n_modes, low=1, high=500)
    if rpm.ndim != 1 or rpm.size < 1:
        raise ParameterError("rpm: give at least one speed")
    for value in rpm:
        check_nonnegative("rpm", value, "rpm")
    if np.any(np.diff(rpm) <= 0):
        raise ParameterError("rpm: speeds must be strictly increasing")
    check_choice("supports", supports, SUPPORT_OPTIONS)
    info = {"supports": supports}
    if isinstance(model, BHA):
        bha = model
        model, mesh_info = _model_for(bha, n_modes, supports, mass, axial_preload, max_element_length)
        info.update(mesh_info)
    else:
        bha = model.bha
        info["supports"] = model.info.get("supports", supports)
    if excitations is None:
        excitations = (1, bha.bit.blades) if bha is not None and bha.bit.blades > 1 else (1,)
    excitations = tuple(int(check_range("excitation", k, 1, 1000)) for k in excitations)
    check_stability(model)

    candidates = n_modes + max(6, n_modes // 2)
    solver = _DampedModeSolver(model, method)
    solver.calibrate(rpm[-1] * RPM, candidates)
    weights = np.sqrt(_phys_mass_weights(model))
    shape = (rpm.size, n_modes)
    freq, zeta, logdec = np.zeros(shape), np.zeros(shape), np.zeros(shape)
    whirl = np.empty(shape, dtype=object)
    shapes_per_speed = []
    previous = None
    from tqdm import tqdm
    for i, speed in enumerate(tqdm(rpm, desc="Campbell", unit="speed", disable=None if progress is None else not progress,
                                   leave=False)):
        modes: ModeSet = solver.solve(speed * RPM, candidates)
        if modes.eigenvalues.size < n_modes:
            raise ParameterError(f"only {modes.eigenvalues.size} oscillatory modes exist at {speed:g} rpm; "
                                 f"ask for n_modes <= {modes.eigenvalues.size}")
        if previous is None:
            pick = np.arange(n_modes)
        else:
            mac = mac_matrix(weights[:, None] * previous, weights[:, None] * modes.shapes)
            rows, cols = linear_sum_assignment(-mac)
            pick = cols[np.argsort(rows)]
        chosen = modes.take(pick)
        freq[i], zeta[i], logdec[i], whirl[i] = (chosen.frequency_hz, chosen.damping_ratio, chosen.log_dec,
                                                 chosen.whirl)
        previous = chosen.shapes
        shapes_per_speed.append(chosen.shapes)
    info.update(method=solver.method, candidates=candidates, n_coordinates=model.n,
                basis_change=solver.basis_change, n_elements=model.info.get("n_elements"))
    return CampbellResults(rpm=rpm, frequency_hz=freq, damping_ratio=zeta, log_dec=logdec, whirl=whirl,
                           model=model, excitations=excitations, info=info, _solver=solver,
                           _shapes=shapes_per_speed)


def main(argv=None) -> int:
    parser = ArgumentParser(prog="campbell.py", description="Campbell diagram and critical speeds of a BHA.")
    parser.add_argument("bha_file", nargs="?", help="BHA TOML file (default: the built-in thesis BHA)")
    parser.add_argument("--rpm", default="0:200:41", help="START:STOP:N rotary speeds in rpm (default 0:200:41)")
    parser.add_argument("--modes", type=int, default=10, help="number of modes to track (default 10)")
    parser.add_argument("--excitation", default=None,
                        help="comma-separated excitation orders (default: 1 and the bit's blade count)")
    parser.add_argument("--supports", default="pinned", choices=SUPPORT_OPTIONS,
                        help="lateral support at stabilizers and bit (default pinned)")
    parser.add_argument("--mass", default="consistent", choices=("consistent", "lumped"))
    parser.add_argument("--no-preload", action="store_true", help="ignore the static axial load (K_G)")
    parser.add_argument("--max-element-length", type=float, default=None,
                        help="mesh size in m (default: refined until the modes converge)")
    parser.add_argument("--out", default="out/campbell", help="output folder (default out/campbell)")
    args = parser.parse_args(argv)

    start, stop, count = parse_range(args.rpm, "--rpm")
    if start < 0:
        raise CliError(f"--rpm {args.rpm!r}: START = {start:g} rpm must be >= 0")
    rpm = np.linspace(start, stop, count)
    if args.modes < 1 or args.modes > 500:
        raise CliError(f"--modes {args.modes}: valid range is 1..500")
    excitations = None
    if args.excitation is not None:
        excitations = parse_int_list(args.excitation, "--excitation")
        if min(excitations) < 1:
            raise CliError(f"--excitation {args.excitation!r}: orders must be >= 1")
    if args.max_element_length is not None:
        check_positive("--max-element-length", args.max_element_length, "m")
    bha = load_bha(args.bha_file) if args.bha_file else thesis_bha()
    result = campbell(bha, rpm, args.modes, excitations, supports=args.supports, mass=args.mass,
                      axial_preload=not args.no_preload, max_element_length=args.max_element_length,
                      progress=True)
    out = Path(args.out)
    campbell_csv, critical_csv = result.to_csv(out)
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    ax = result.plot()
    png = out / "campbell.png"
    ax.figure.tight_layout()
    ax.figure.savefig(png, dpi=130)
    plt.close(ax.figure)
    crit = result.critical_speeds()
    print(f"{bha.name}: {result.n_modes} modes over {rpm[0]:g}-{rpm[-1]:g} rpm "
          f"({result.info['n_elements']} elements, {result.info['method']} solver)")
    for row in crit[:12]:
        print(f"  {row['excitation']}X crosses mode {row['mode']} ({row['whirl']}) at {row['rpm']:.4g} rpm, "
              f"{row['frequency_hz']:.4g} Hz")
    if len(crit) > 12:
        print(f"  ... {len(crit) - 12} more in {critical_csv}")
    print(f"wrote {campbell_csv}, {critical_csv}, {png}")
    return 0


if __name__ == "__main__":
    sys.exit(run(main))
