"""Unbalance (forced, synchronous) response of a BHA or rotor against rotary speed.

    python analysis/unbalance_response.py [BHA_FILE] --rpm 0:200:401 --nodes 6,7 --out out/unbalance

An unbalance ``m e`` at a node, at angle ``phase`` from +y when the spin
angle is zero, is a force of magnitude ``m e Omega^2`` rotating with the
string: ``f_y + i f_z = m e Omega^2 exp(i (Omega t + phase))``. The steady
response is ``u(t) = Re(U exp(i Omega t))`` with

    (K - Omega^2 M + i Omega (C + Omega G)) U = F

solved directly at each speed (no modal truncation). For each chosen node
it reports the amplitude and phase of y and z (phase of the response
relative to the unbalance force, negative = lag, unwrapped along the
speed) and the orbit's major semi-axis. Peaks of the major semi-axis are
located and refined, and reported as API 684 does: peak speed ``N_c``,
half-power speeds ``N_1 < N_c < N_2`` (amplitude ``peak / sqrt(2)``),
amplification factor ``AF = N_c / (N_2 - N_1)``, the separation margin
API 684/617 requires (none for AF < 2.5; ``min(16, 17 (1 - 1/(AF - 1.5)))``
% below the operating range, ``min(26, 10 + 17 (1 - 1/(AF - 1.5)))`` %
above it) and, with an operating range, the actual margin.

Writes ``response.csv``, ``peaks.csv``, ``summary.json``, ``bode.png`` and
``polar.png``. Without BHA_FILE it uses the thesis BHA and its imbalance
(60.41 kg m at node 6). The same from Python::

    from downhole_dynamics.analysis.unbalance_response import unbalance_response
    result = unbalance_response(thesis_bha(), rpm=np.linspace(1, 200, 400), nodes=[6, 7])
    result.peaks(); result.save("out/unbalance")
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla
from scipy.optimize import brentq, minimize_scalar


from downhole_dynamics.analysis._cli import (ArgumentParser, CliError, add_fe_model_arguments, add_output_arguments,
                                             fe_model_options, parse_int_list, parse_range, prepare_output_dir, run)
from downhole_dynamics.bha import BHA, Imbalance, load_bha, thesis_bha
from downhole_dynamics.blas import with_single_threaded_blas
from downhole_dynamics.conventions import AXIAL, DOFS_PER_NODE, LAT_Y, LAT_Z, SPIN
from downhole_dynamics.fem import SUPPORT_OPTIONS, StructuralModel, assemble
from downhole_dynamics.results import Results
from downhole_dynamics.units import RPM
from downhole_dynamics.validation import check_speed_grid, ParameterError, check_choice, check_nonnegative

__all__ = ["unbalance_response", "UnbalanceResponse", "unbalance_force", "api684_required_margin",
           "synchronous_response", "main"]

HALF_POWER = 1.0 / math.sqrt(2.0)


def api684_required_margin(amplification_factor: float, below_operating: bool) -> float:
    """Separation margin (fraction of speed) API 684/617 asks of a critical speed.

    0 for a critically damped peak (AF < 2.5); below the operating range
    min(16, 17 (1 - 1/(AF - 1.5))) %, above it min(26, 10 + 17 (1 - 1/(AF - 1.5))) %.
    """
    af = amplification_factor
    if not math.isfinite(af):
        base = 17.0
    elif af < 2.5:
        return 0.0
    else:
        base = 17.0 * (1.0 - 1.0 / (af - 1.5))
    return (min(16.0, base) if below_operating else min(26.0, 10.0 + base)) / 100.0


def unbalance_force(model: StructuralModel, imbalances, spin_speed: float) -> np.ndarray:
    """Complex physical force amplitude F (N) of the imbalances at ``spin_speed`` (rad/s)."""
    force = np.zeros(model.n_phys, complex)
    for imb in imbalances:
        node = model.node_of(imb.node)
        magnitude = imb.unbalance * spin_speed**2 * np.exp(1j * imb.phase)
        force[model.phys_dof(node, LAT_Y)] += magnitude
        force[model.phys_dof(node, LAT_Z)] += -1j * magnitude   # z lags y by a quarter turn (forward)
    return force


class _SynchronousSolver:
    """Direct solve of the synchronous problem; lateral coordinates only when they decouple."""

    def __init__(self, model: StructuralModel):
        self.model = model
        self.G = model.gyroscopic_matrix()
        phys = np.arange(model.n_phys) if model.T is None else (model.T if model.T.ndim == 1 else None)
        lateral = None
        if phys is not None:
            kind = phys % DOFS_PER_NODE
            lateral = np.flatnonzero(~np.isin(kind, (AXIAL, SPIN)))
            other = np.flatnonzero(np.isin(kind, (AXIAL, SPIN)))
            for X in (model.M, model.K, model.C, self.G):
                if np.any(X[np.ix_(lateral, other)] != 0) or np.any(X[np.ix_(other, lateral)] != 0):
                    lateral = None
                    break
        # the lateral problem alone: axial and torsional DOFs carry no unbalance force and may be
        # unrestrained (singular at low speed) in a machine rotor
        self.keep = np.arange(model.n) if lateral is None else lateral
        sub = np.ix_(self.keep, self.keep)
        self.M, self.K, self.C, self.Gs = model.M[sub], model.K[sub], model.C[sub], self.G[sub]

    def solve(self, spin_speed: float, force_phys: np.ndarray) -> np.ndarray:
        """Physical complex response U (n_phys) to physical force amplitude F at spin ``spin_speed``."""
        m = self.model
        if spin_speed == 0.0:
            return np.zeros(m.n_phys, complex)
        f = m.to_generalized(force_phys)[self.keep]
        A = self.K - spin_speed**2 * self.M + 1j * spin_speed * (self.C + spin_speed * self.Gs)
        q = np.zeros(m.n, complex)
        q[self.keep] = sla.solve(A, f, check_finite=False)
        return m.to_physical(q)


@with_single_threaded_blas
def synchronous_response(model: StructuralModel, imbalances, spin_speeds) -> np.ndarray:
    """Physical complex responses U (n_speeds, n_phys) to ``imbalances`` at ``spin_speeds`` (rad/s)."""
    solver = _SynchronousSolver(model)
    return np.array([solver.solve(w, unbalance_force(model, imbalances, w)) for w in np.atleast_1d(spin_speeds)])


def _orbit_axes(uy, uz):
    """Major and minor semi-axes of the orbit y = Re(uy e^{it}), z = Re(uz e^{it})."""
    forward = np.abs(uy + 1j * uz) / 2       # circle travelled like the spin
    backward = np.abs(np.conj(uy) + 1j * np.conj(uz)) / 2
    return forward + backward, np.abs(forward - backward)


@dataclass
class UnbalanceResponse(Results):
    """Synchronous response at ``nodes`` (description node numbers) over ``rpm``.

    ``response[node]`` holds complex amplitudes ``y``, ``z`` (m) per speed.
    """

    rpm: np.ndarray
    nodes: list[int]
    y: np.ndarray            # (n_speeds, n_nodes) complex, m
    z: np.ndarray
    model: StructuralModel
    imbalances: tuple
    operating_range: tuple[float, float] | None = None
    info: dict = field(default_factory=dict)
    _solver: object = None

    # -- derived quantities ------------------------------------------------------
    @property
    def major_axis(self) -> np.ndarray:
        return _orbit_axes(self.y, self.z)[0]

    def _force_phase(self):
        """Angle of the resultant unbalance force in y at phi = 0 (rad); responses are referred to it."""
        total = sum(imb.unbalance * np.exp(1j * imb.phase) for imb in self.imbalances)
        return float(np.angle(total)) if abs(total) > 0 else 0.0

    def phase_deg(self, component: str = "y") -> np.ndarray:
        """Phase of the response relative to the unbalance force (deg, negative = lag), unwrapped in speed."""
        values = self.y if component == "y" else self.z
        reference = self._force_phase() + (0.0 if component == "y" else -np.pi / 2)
        return np.degrees(np.unwrap(np.angle(values) - reference, axis=0))

    def _amplitude_at(self, rpm: float, column: int) -> float:
        w = rpm * RPM
        u = self._solver.solve(w, unbalance_force(self.model, self.imbalances, w))
        node = self.model.node_of(self.nodes[column])
        uy, uz = u[self.model.phys_dof(node, LAT_Y)], u[self.model.phys_dof(node, LAT_Z)]
        return float(_orbit_axes(uy, uz)[0])

    # -- peaks ---------------------------------------------------------------------
    def peaks(self) -> list[dict]:
        """Resonance peaks of the major semi-axis at each node, API 684 style."""
        if "_peaks" not in self.info:
            self.info["_peaks"] = [p for column in range(len(self.nodes)) for p in self._node_peaks(column)]
        return [dict(p) for p in self.info["_peaks"]]

    def _node_peaks(self, column: int) -> list[dict]:
        amplitude = self.major_axis[:, column]
        rpm = self.rpm
        out = []
        for i in range(1, rpm.size - 1):
            if not (amplitude[i] > amplitude[i - 1] and amplitude[i] >= amplitude[i + 1]):
                continue
            found = minimize_scalar(lambda r: -self._amplitude_at(r, column), bounds=(rpm[i - 1], rpm[i + 1]),
                                    method="bounded", options={"xatol": 1e-9 * rpm[i + 1]})
            peak_rpm, peak = float(found.x), -float(found.fun)
            level = HALF_POWER * peak
            low = self._half_power(column, i, -1, peak_rpm, level)
            high = self._half_power(column, i, +1, peak_rpm, level)
            af = peak_rpm / (high - low) if np.isfinite(low) and np.isfinite(high) else math.inf
            row = dict(node=self.nodes[column], peak_rpm=peak_rpm, peak_amplitude_m=peak,
                       half_power_low_rpm=low, half_power_high_rpm=high, amplification_factor=af)
            row.update(self._margins(peak_rpm, af))
            out.append(row)
        return out

    def _half_power(self, column, i, direction, peak_rpm, level) -> float:
        """Speed on one side of the peak where the amplitude falls to ``level`` (nan if not in range)."""
        amplitude = self.major_axis[:, column]
        j = i
        while 0 <= j + direction < self.rpm.size and amplitude[j + direction] > level:
            j += direction
        if not 0 <= j + direction < self.rpm.size:
            return math.nan
        inner = peak_rpm if j == i else float(self.rpm[j])
        outer = float(self.rpm[j + direction])
        lo, hi = sorted((inner, outer))
        return brentq(lambda r: self._amplitude_at(r, column) - level, lo, hi, xtol=1e-10 * hi)

    def _margins(self, peak_rpm, af) -> dict:
        if self.operating_range is None:
            return dict(required_margin_below_pct=100 * api684_required_margin(af, True),
                        required_margin_above_pct=100 * api684_required_margin(af, False),
                        actual_margin_pct=math.nan, margin_ok="")
        low, high = self.operating_range
        if peak_rpm < low:
            required, actual = api684_required_margin(af, True), (low - peak_rpm) / peak_rpm
        elif peak_rpm > high:
            required, actual = api684_required_margin(af, False), (peak_rpm - high) / high
        else:
            required, actual = api684_required_margin(af, True), -0.0
        return dict(required_margin_below_pct=100 * api684_required_margin(af, True),
                    required_margin_above_pct=100 * api684_required_margin(af, False),
                    actual_margin_pct=100 * actual, margin_ok="yes" if actual >= required and
                    not (low <= peak_rpm <= high and required > 0) else "no")

    # -- Results -------------------------------------------------------------------
    def tables(self):
        n_speeds = self.rpm.size
        response = {"rpm": np.repeat(self.rpm, len(self.nodes)), "node": np.tile(self.nodes, n_speeds)}
        major, minor = _orbit_axes(self.y, self.z)
        response.update(amplitude_y_m=np.abs(self.y).ravel(), phase_y_deg=self.phase_deg("y").ravel(),
                        amplitude_z_m=np.abs(self.z).ravel(), phase_z_deg=self.phase_deg("z").ravel(),
                        major_axis_m=major.ravel(), minor_axis_m=minor.ravel())
        peaks = self.peaks()
        columns = ("node", "peak_rpm", "peak_amplitude_m", "half_power_low_rpm", "half_power_high_rpm",
                   "amplification_factor", "required_margin_below_pct", "required_margin_above_pct",
                   "actual_margin_pct", "margin_ok")
        return {"response": response, "peaks": {c: [p[c] for p in peaks] for c in columns}}

    def summary(self):
        return {"nodes": self.nodes, "rpm_range": [float(self.rpm[0]), float(self.rpm[-1])],
                "imbalances": [dict(node=i.node, unbalance_kg_m=i.unbalance, phase_deg=math.degrees(i.phase))
                               for i in self.imbalances],
                "operating_range_rpm": list(self.operating_range) if self.operating_range else None,
                "peaks": self.peaks(), "n_elements": self.model.info.get("n_elements"),
                "supports": self.info.get("support_description")}

    def figures(self):
        return {"bode": self.plot_bode().figure, "polar": self.plot_polar().figure}

    def plot_bode(self, axes=None):
        """Amplitude (log) and phase against speed, peaks marked, operating range shaded."""
        import matplotlib.pyplot as plt
        if axes is None:
            _, axes = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True, gridspec_kw={"height_ratios": [3, 2]})
        amp_ax, phase_ax = axes
        major = self.major_axis
        phase = self.phase_deg("y")
        for column, node in enumerate(self.nodes):
            line, = amp_ax.semilogy(self.rpm, major[:, column], label=f"node {node}")
            phase_ax.plot(self.rpm, phase[:, column], color=line.get_color())
        peaks = self.peaks()
        # every peak marked; only the six largest labelled, so the labels stay readable
        labelled = sorted(peaks, key=lambda p: -p["peak_amplitude_m"])[:6]
        for p in peaks:
            amp_ax.plot(p["peak_rpm"], p["peak_amplitude_m"], "kv", ms=4)
        for p in labelled:
            af = f"AF {p['amplification_factor']:.3g}" if math.isfinite(p["amplification_factor"]) else "AF n/a"
            amp_ax.annotate(f"{p['peak_rpm']:.4g} rpm\n{af}", (p["peak_rpm"], p["peak_amplitude_m"]), xytext=(0, 6),
                            textcoords="offset points", ha="center", fontsize=7)
        if peaks:
            low, high = amp_ax.get_ylim()
            amp_ax.set_ylim(low, high * 30)    # room for the labels under the title
        if self.operating_range:
            for ax in axes:
                ax.axvspan(*self.operating_range, color="tab:green", alpha=0.12, lw=0,
                           label="operating range" if ax is amp_ax else None)
        amp_ax.set_ylabel("orbit major semi-axis (m)")
        phase_ax.set_ylabel("phase of y vs unbalance (deg)")
        phase_ax.set_xlabel("rotary speed (rpm)")
        name = self.model.bha.name if self.model.bha is not None else "model"
        amp_ax.set_title(f"Unbalance response: {name}\n{self.info.get('support_description', '')}", fontsize=9.5)
        amp_ax.legend(fontsize=8)
        for ax in axes:
            ax.grid(alpha=0.3, which="both")
        amp_ax.figure.tight_layout()
        return amp_ax

    def plot_polar(self, ax=None):
        """Polar (Nyquist) plot of the y response: amplitude and phase, speed along the curve."""
        import matplotlib.pyplot as plt
        if ax is None:
            _, ax = plt.subplots(figsize=(6, 6), subplot_kw={"projection": "polar"})
        phase = np.radians(self.phase_deg("y"))
        for column, node in enumerate(self.nodes):
            ax.plot(phase[:, column], np.abs(self.y[:, column]), label=f"node {node}")
        for p in self.peaks():
            column = self.nodes.index(p["node"])
            i = int(np.argmin(np.abs(self.rpm - p["peak_rpm"])))
            ax.annotate(f"{p['peak_rpm']:.4g} rpm", (phase[i, column], np.abs(self.y[i, column])), fontsize=7)
        ax.set_title("Polar plot: y amplitude (m) and phase vs unbalance (deg)", fontsize=9.5)
        ax.legend(fontsize=8, loc="lower left", bbox_to_anchor=(-0.1, -0.1))
        return ax


@with_single_threaded_blas
def unbalance_response(model: StructuralModel | BHA, rpm=None, nodes=None, imbalances=None, *,
                       supports: str = "wall_springs", mass: str = "consistent", axial_preload: bool = True,
                       max_element_length: float | None = None, operating_range=None,
                       progress: bool | None = None) -> UnbalanceResponse:
    """Synchronous unbalance response of a BHA (or an assembled model).

    ``imbalances`` default to the BHA's; ``nodes`` (description nodes) to the
    imbalance nodes and the bit. ``supports`` defaults to ``"wall_springs"``:
    pinned stabilizers would carry an unbalance sitting on one straight to ground. A BHA is meshed with ``max_element_length``
    or, by default, the converged Campbell mesh for the modes below 1.5 x the
    top speed.
    """
    rpm = np.linspace(0.0, 200.0, 401) if rpm is None else np.asarray(rpm, float)
    rpm = check_speed_grid("rpm", rpm)
    check_choice("supports", supports, SUPPORT_OPTIONS)
    info = {}
    if isinstance(model, BHA):
        bha = model
        if max_element_length is None:
            from downhole_dynamics.analysis.campbell import converged_mesh
            max_element_length, change = converged_mesh(bha, None, supports=supports, mass=mass,
                                                        axial_preload=axial_preload,
                                                        below_hz=max(1.5 * rpm[-1] / 60.0, 1e-3))
            info["mesh_convergence_change"] = change
        model = assemble(bha, max_element_length=max_element_length, supports=supports, mass=mass,
                         axial_preload=axial_preload)
    bha = model.bha
    imbalances = tuple(imbalances if imbalances is not None else (bha.imbalances if bha is not None else ()))
    if not imbalances:
        raise ParameterError("imbalances: none given and the BHA has no [[imbalances]]")
    pinned = set(model.info.get("support_nodes", ())) if model.info.get("supports") == "pinned" else set()
    for imb in imbalances:
        if model.node_of(imb.node) in pinned:   # node_of also validates the number
            raise ParameterError(f"imbalance at node {imb.node} sits on a pinned support (supports='pinned'): "
                                 f"its force goes straight to ground; use supports='wall_springs' or 'free'")
    if nodes is None:
        nodes = sorted({imb.node for imb in imbalances} | ({bha.bit_node} if bha is not None else set()))
    nodes = [int(n) for n in nodes]
    for node in nodes:
        model.node_of(node)
    if operating_range is not None:
        low, high = (float(v) for v in operating_range)
        check_nonnegative("operating_range start", low, "rpm")
        if not high > low:
            raise ParameterError(f"operating_range = ({low:g}, {high:g}) rpm: the end must exceed the start")
        operating_range = (low, high)
    from downhole_dynamics.analysis.campbell import describe_supports
    info["support_description"] = describe_supports(model, model.info.get("supports", supports))
    solver = _SynchronousSolver(model)
    y = np.zeros((rpm.size, len(nodes)), complex)
    z = np.zeros_like(y)
    dofs_y = [model.phys_dof(model.node_of(n), LAT_Y) for n in nodes]
    dofs_z = [model.phys_dof(model.node_of(n), LAT_Z) for n in nodes]
    from tqdm import tqdm
    for i, speed in enumerate(tqdm(rpm, desc="unbalance response", unit="speed", leave=False,
                                   disable=None if progress is None else not progress)):
        w = speed * RPM
        u = solver.solve(w, unbalance_force(model, imbalances, w))
        y[i], z[i] = u[dofs_y], u[dofs_z]
    info.update(n_elements=model.info.get("n_elements"), max_element_length_m=max_element_length)
    return UnbalanceResponse(rpm=rpm, nodes=nodes, y=y, z=z, model=model, imbalances=imbalances,
                             operating_range=operating_range, info=info, _solver=solver)


def _parse_unbalance(text: str) -> Imbalance:
    parts = text.split(":")
    if len(parts) not in (2, 3):
        raise CliError(f"--unbalance {text!r}: expected NODE:KG_M[:PHASE_DEG], e.g. 6:0.5:90")
    try:
        node, value = int(parts[0]), float(parts[1])
        phase = math.radians(float(parts[2])) if len(parts) == 3 else 0.0
    except ValueError:
        raise CliError(f"--unbalance {text!r}: NODE must be an integer, KG_M and PHASE_DEG numbers") from None
    return Imbalance(node=node, unbalance=value, phase=phase)


def main(argv=None) -> int:
    parser = ArgumentParser(prog="unbalance_response.py",
                            description="Unbalance response (Bode, polar, peaks, API 684 margins) of a BHA.")
    parser.add_argument("bha_file", nargs="?", help="BHA TOML file (default: the built-in thesis BHA)")
    parser.add_argument("--rpm", default="0:200:401", help="START:STOP:N rotary speeds in rpm (default 0:200:401)")
    parser.add_argument("--nodes", default=None, help="comma-separated description nodes to report "
                                                      "(default: the imbalance nodes and the bit)")
    parser.add_argument("--unbalance", action="append", default=None, metavar="NODE:KG_M[:PHASE_DEG]",
                        help="an unbalance (repeatable); default: the [[imbalances]] of the file")
    parser.add_argument("--operating", default=None, metavar="MIN:MAX",
                        help="operating speed range in rpm, for the actual separation margins")
    add_fe_model_arguments(parser, supports_default="wall_springs",
                           supports_help="lateral support at stabilizers and bit (default wall_springs: the borehole "
                                         "wall stiffness; pinned would ground an unbalance at a stabilizer)",
                           mesh_help="mesh size in m (default: refined until the modes below 1.5x the top speed "
                                     "converge)")
    add_output_arguments(parser, resume=False, default="out/unbalance")
    args = parser.parse_args(argv)

    start, stop, count = parse_range(args.rpm, "--rpm")
    if start < 0:
        raise CliError(f"--rpm {args.rpm!r}: START = {start:g} rpm must be >= 0")
    if count < 3:
        raise CliError(f"--rpm {args.rpm!r}: N = {count}: give at least 3 speeds to find peaks")
    nodes = parse_int_list(args.nodes, "--nodes") if args.nodes else None
    imbalances = [_parse_unbalance(t) for t in args.unbalance] if args.unbalance else None
    operating = None
    if args.operating:
        parts = args.operating.split(":")
        try:
            operating = tuple(float(p) for p in parts)
        except ValueError:
            operating = ()
        if len(operating) != 2 or not operating[1] > operating[0] or operating[0] < 0:
            raise CliError(f"--operating {args.operating!r}: expected MIN:MAX rpm with 0 <= MIN < MAX")
    model_options = fe_model_options(args)
    bha = load_bha(args.bha_file) if args.bha_file else thesis_bha()
    out = prepare_output_dir(args.out, overwrite=args.overwrite)
    result = unbalance_response(bha, np.linspace(start, stop, count), nodes, imbalances, **model_options,
                                operating_range=operating,
                                progress=True)
    import matplotlib
    matplotlib.use("Agg")
    written = result.save(out)
    print(f"{bha.name}: unbalance response at node(s) {', '.join(map(str, result.nodes))}, "
          f"{start:g}-{stop:g} rpm ({result.info['n_elements']} elements; {result.info['support_description']})")
    for p in result.peaks()[:12]:
        margin = "" if not math.isfinite(p["actual_margin_pct"]) else (
            f", margin {p['actual_margin_pct']:.3g} % ({'ok' if p['margin_ok'] == 'yes' else 'NOT ok'})")
        af = (f"AF {p['amplification_factor']:.4g}" if math.isfinite(p["amplification_factor"])
              else "AF n/a (half-power points not resolved: neighbouring peaks)")
        print(f"  node {p['node']}: peak {p['peak_amplitude_m']:.4g} m at {p['peak_rpm']:.5g} rpm, "
              f"{af}, API 684 margin required "
              f"{p['required_margin_below_pct']:.3g} % below / {p['required_margin_above_pct']:.3g} % above{margin}")
    if len(result.peaks()) > 12:
        print(f"  ... {len(result.peaks()) - 12} more in {written['peaks.csv']}")
    print("wrote " + ", ".join(str(p) for p in written.values()))
    return 0


if __name__ == "__main__":
    sys.exit(run(main))
