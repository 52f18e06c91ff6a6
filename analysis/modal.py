"""Modal analysis and model reduction of a structural model.

* :func:`damped_modes` - complex modes of ``M q'' + (C + Omega G) q' + K q = 0``
  at a spin speed, classified (forward/backward/mixed whirl, axial, torsional).
* :func:`modal_analysis` - a results object with frequencies, damping and
  mode-shape plots along the BHA.
* :func:`modal_truncation` and :func:`craig_bampton` - reduced models
  (:class:`~downhole_dynamics.fem.StructuralModel` with a basis ``T``) that
  :class:`systems.timoshenko_bha.TimoshenkoBHA` runs with the same ports.
* :func:`frequency_errors` - the errors of a reduced model's frequencies.

Solvers. ``method="dense"`` solves the full first-order eigenproblem. For
large models ``"projected"`` uses the structure of a straight BHA: axial,
torsional and lateral motions decouple in the linear model, the first two do
not depend on spin, and the lateral problem at each speed is solved in the
span of the lowest undamped non-spinning lateral modes (a Ritz basis,
doubled until the requested eigenvalues at the highest speed change by less
than ``tolerance``, 1e-7 relative; the tests compare it with the dense
solver). ``"auto"`` picks dense up to 60
coordinates and for models whose groups couple (reduced bases).

Whirl. For a mode ``exp(lambda t)`` with ``Im(lambda) > 0``, the orbit of node
i has signed ellipticity ``kappa_i = 2 Im(u_y conj(u_z)) / (|u_y|^2 + |u_z|^2)``:
+1 a circle travelled like the spin (+y to +z, forward), -1 backward. A mode
is forward (backward) if every node with appreciable lateral motion whirls
forward (backward), mixed otherwise. Modes whose kinetic energy is mostly
axial or torsional are labelled ``axial`` / ``torsional``. At exactly zero
spin the forward/backward pairs are degenerate; modes are then computed at
``ZERO_SPEED_EPS`` rad/s so each pair splits into its forward and backward
members (frequency change below 1e-9 relative).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from downhole_dynamics.blas import with_single_threaded_blas
from downhole_dynamics.conventions import AXIAL, DOFS_PER_NODE, LAT_Y, LAT_Z, SPIN, TILT_Y, TILT_Z
from downhole_dynamics.fem import StructuralModel, check_dense_memory
from downhole_dynamics.results import Results
from downhole_dynamics.validation import ParameterError, check_choice, check_integer

__all__ = [
    "ModeSet", "damped_modes", "modal_analysis", "ModalResults", "classify_modes", "mac_matrix",
    "modal_truncation", "craig_bampton", "frequency_errors", "undamped_frequencies",
    "check_stability", "DampedModeSolver", "physical_mass_weights", "ZERO_SPEED_EPS", "WHIRL_LABELS", "rigid_body_basis", "RIGID_TOL", "lowest_eigenpairs",
]

ZERO_SPEED_EPS = 1e-3  # rad/s, used in place of exactly zero spin (see module docstring)
WHIRL_LABELS = ("forward", "backward", "mixed", "axial", "torsional")
OSCILLATORY_TOL = 1e-7   # |Im lambda| / |lambda| below this: an overdamped (real) eigenvalue
# K eigenvalues below RIGID_TOL times the largest are its null space (rigid-body motions): they
# come out at ~1e-16 of it; the softest real restraint of the thesis BHA (FEM_BHA.m's 1 N/m axial
# spring on a 1 m mesh) sits at 1e-10.
RIGID_TOL = 1e-13


@dataclass
class ModeSet:
    """Complex modes at one spin speed, sorted by damped frequency.

    ``eigenvalues`` lambda (1/s) with Im > 0 (rigid-body, zero-frequency
    eigenvalues excluded and counted in ``n_rigid``), ``shapes`` the physical DOF
    vectors (n_phys, n_modes), ``whirl`` labels, ``basis_change`` the
    relative eigenvalue change on the last doubling of the projected solver's
    Ritz basis (0 for the dense solver).
    """

    spin_speed: float
    eigenvalues: np.ndarray
    shapes: np.ndarray
    whirl: np.ndarray
    basis_change: float = 0.0
    n_rigid: int = 0     # near-zero (rigid-body) eigenvalues left out

    @property
    def frequency_hz(self) -> np.ndarray:
        return np.abs(self.eigenvalues.imag) / (2 * np.pi)

    @property
    def damping_ratio(self) -> np.ndarray:
        return -self.eigenvalues.real / np.abs(self.eigenvalues)

    @property
    def log_dec(self) -> np.ndarray:
        zeta = self.damping_ratio
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(zeta < 1, 2 * np.pi * zeta / np.sqrt(np.clip(1 - zeta**2, 1e-300, None)), np.inf)

    def take(self, index) -> "ModeSet":
        return ModeSet(self.spin_speed, self.eigenvalues[index], self.shapes[:, index], self.whirl[index],
                       self.basis_change, self.n_rigid)


def physical_mass_weights(model: StructuralModel) -> np.ndarray:
    """Per physical DOF weights for kinetic-energy fractions (diagonal of the physical mass)."""
    weights = model.info.get("phys_mass_diag")
    if weights is None:
        if model.T is None:
            weights = np.clip(np.diag(model.M).copy(), 0, None)
        else:
            raise ParameterError("model has no phys_mass_diag in info (assemble() stores it)")
        model.info["phys_mass_diag"] = weights
    return weights


def classify_modes(model: StructuralModel, shapes: np.ndarray) -> np.ndarray:
    """Whirl label of each physical mode shape column (see module docstring)."""
    w = physical_mass_weights(model)
    n_nodes = model.n_nodes
    u = shapes.reshape(n_nodes, DOFS_PER_NODE, -1)
    wn = w.reshape(n_nodes, DOFS_PER_NODE)[:, :, None]
    energy = wn * np.abs(u) ** 2
    lateral = energy[:, [LAT_Y, LAT_Z, TILT_Y, TILT_Z]].sum(axis=(0, 1))
    axial = energy[:, AXIAL].sum(axis=0)
    torsion = energy[:, SPIN].sum(axis=0)
    total = lateral + axial + torsion + 1e-300
    uy, uz = u[:, LAT_Y], u[:, LAT_Z]
    amplitude = np.abs(uy) ** 2 + np.abs(uz) ** 2
    with np.errstate(invalid="ignore", divide="ignore"):
        kappa = 2 * np.imag(uy * np.conj(uz)) / amplitude
    labels = []
    for j in range(shapes.shape[1]):
        if axial[j] / total[j] > 0.5:
            labels.append("axial")
            continue
        if torsion[j] / total[j] > 0.5:
            labels.append("torsional")
            continue
        significant = amplitude[:, j] > 1e-4 * amplitude[:, j].max()
        k = kappa[significant, j]
        if np.all(k > 0):
            labels.append("forward")
        elif np.all(k < 0):
            labels.append("backward")
        else:
            labels.append("mixed")
    return np.array(labels, dtype=object)


def mac_matrix(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Modal assurance criterion between the columns of ``a`` and ``b`` (complex)."""
    num = np.abs(a.conj().T @ b) ** 2
    den = np.outer(np.sum(np.abs(a) ** 2, axis=0), np.sum(np.abs(b) ** 2, axis=0))
    return num / np.where(den > 0, den, 1.0)


# Above this many coordinates the lowest undamped eigenpairs come from sparse shift-invert
# Lanczos on the banded FE matrices (seconds) instead of a dense eigh (O(n^3): minutes at 5,000).
DENSE_EIGH_LIMIT = 800


def lowest_eigenpairs(A, B=None, n_modes: int | None = None, below: float | None = None,
                      vectors: bool = False):
    """Lowest eigenvalues (and eigenvectors) of the symmetric pencil (A, B): the ``n_modes``
    lowest, or all below ``below``. Dense ``eigh`` for small models, sparse shift-invert
    Lanczos (``scipy.sparse.linalg.eigsh``) about a small negative shift above
    DENSE_EIGH_LIMIT coordinates (singular A, rigid-body modes, allowed)."""
    A = _sym(np.asarray(A))
    B = None if B is None else _sym(np.asarray(B))
    size = A.shape[0]
    if size <= DENSE_EIGH_LIMIT:
        kwargs = dict(subset_by_value=(-np.inf, below)) if below is not None else dict(
            subset_by_index=[0, min(n_modes, size) - 1])
        result = sla.eigh(A, B, eigvals_only=not vectors, **kwargs)
        return result
    import scipy.sparse as sp
    from scipy.sparse.linalg import eigsh
    A_s = sp.csc_matrix(A)
    B_s = None if B is None else sp.csc_matrix(B)
    norm_b = 1.0 if B is None else np.abs(B).sum(axis=0).max()
    shift = -1e-12 * np.abs(A).sum(axis=0).max() / norm_b   # keeps A - shift B regular when A is singular
    k = min(n_modes if n_modes is not None else 16, size - 2)
    while True:
        values, vecs = eigsh(A_s, k=k, M=B_s, sigma=shift, which="LM")
        order = np.argsort(values)
        values, vecs = values[order], vecs[:, order]
        if below is None or values[-1] > below or k >= size - 2:
            break
        k = min(2 * k, size - 2)
    if below is not None:
        keep = values <= below
        values, vecs = values[keep], vecs[:, keep]
    return (values, vecs) if vectors else values


@with_single_threaded_blas
def check_stability(model: StructuralModel) -> None:
    """Refuse a model whose stiffness has a negative eigenvalue (buckled or unstable)."""
    K = 0.5 * (model.K + model.K.T)
    lowest = lowest_eigenpairs(K, model.M, n_modes=1)[0]
    scale = np.abs(np.diag(K)).max() / np.abs(np.diag(model.M)).max()
    if lowest < -1e-9 * scale:
        loads = model.bha.loads if model.bha is not None else None
        wob = f" (WOB = {loads.wob / 1e3:.6g} kN)" if loads is not None else ""
        raise ParameterError(
            f"the assembly is unstable under its static axial load{wob}: lowest stiffness eigenvalue "
            f"omega^2 = {lowest:.4g} 1/s^2 < 0 (buckled, or free-free with a compressive end load). "
            f"Add lateral supports (supports='pinned' or 'wall_springs'), reduce the WOB, or drop the "
            f"preload (axial_preload=False)")


def _first_order_eig(M, D, K):
    """Eigenpairs of M q'' + D q' + K q = 0 via the standard first-order matrix.

    M is symmetric positive definite; a Cholesky solve forms M^-1 K and M^-1 D
    (a generalized (A, B) pencil costs about 3x more here).
    """
    n = M.shape[0]
    factor = sla.cho_factor(_sym(M))
    A = np.zeros((2 * n, 2 * n))
    A[:n, n:] = np.eye(n)
    A[n:, :n] = -sla.cho_solve(factor, K)
    A[n:, n:] = -sla.cho_solve(factor, D)
    lam, vec = sla.eig(A, overwrite_a=True, check_finite=False)
    return lam, vec[:n]


def rigid_body_basis(K: np.ndarray, M: np.ndarray) -> np.ndarray:
    """M-orthonormal basis (n, n_rigid) of the null space of K: the rigid-body motions.

    Found from K alone (eigenvalues below RIGID_TOL times the largest, bounded
    by the largest row sum), so massless or very light DOFs, which push the
    highest frequency up, do not move the threshold.
    """
    Ks = _sym(K)
    scale = float(np.abs(Ks).sum(axis=1).max()) or 1.0
    mu, vec = lowest_eigenpairs(Ks, below=RIGID_TOL * scale, vectors=True)
    null = vec[:, np.abs(mu) <= RIGID_TOL * scale]
    if null.shape[1] == 0:
        return null
    factor = np.linalg.cholesky(_sym(null.T @ M @ null))
    return np.linalg.solve(factor, null.T).T


def _rigid_fraction(null: np.ndarray, M: np.ndarray, vec: np.ndarray) -> np.ndarray:
    """Share of each column's kinetic energy (M-norm) in the rigid-body subspace."""
    if null.shape[1] == 0 or vec.shape[1] == 0:
        return np.zeros(vec.shape[1])
    Mv = M @ vec
    inside = np.sum(np.abs(null.T @ Mv) ** 2, axis=0)
    return inside / np.maximum(np.real(np.sum(np.conj(vec) * Mv, axis=0)), 1e-300)


def _select_oscillatory(lam, vec, null=None, M=None):
    """Oscillatory eigenpairs (Im > 0), sorted by frequency, without rigid-body ones.

    A rigid-body eigenvalue comes out of the dense solver near, not at, zero
    (about sqrt(eps) times the highest frequency) and may pass the
    oscillatory test; it is recognised by its shape: more than half its
    kinetic energy in the null space of K (``null``, see
    :func:`rigid_body_basis`). Returns ``(lam, vec, n_rigid)``.
    """
    finite = np.isfinite(lam)
    lam, vec = lam[finite], vec[:, finite]
    keep = lam.imag > OSCILLATORY_TOL * np.maximum(np.abs(lam), 1e-300)
    lam, vec = lam[keep], vec[:, keep]
    n_rigid = 0
    if null is not None and null.shape[1]:
        elastic = _rigid_fraction(null, M, vec) < 0.5
        n_rigid = int(np.sum(~elastic))
        lam, vec = lam[elastic], vec[:, elastic]
    order = np.argsort(lam.imag)
    return lam[order], vec[:, order], n_rigid


class DampedModeSolver:
    """Caches what does not depend on spin so a speed sweep is cheap."""

    def __init__(self, model: StructuralModel, method: str = "auto", tolerance: float = 1e-7,
                 basis_size: int | None = None):
        check_choice("method", method, ("auto", "dense", "projected"))
        self.model = model
        self.G = model.gyroscopic_matrix()
        physical_mass_weights(model)
        if method == "auto":
            # the projected solver is exact to 1e-7 and much faster once the model has
            # more than a few dozen coordinates; coupled (reduced) models need dense
            method = "dense" if model.n <= 60 or not self._decoupled() else "projected"
        if method == "projected" and not self._decoupled():
            raise ParameterError("method = 'projected' needs a model whose axial, torsional and lateral "
                                 "coordinates decouple (an unreduced straight BHA); use method='dense'")
        self.method = method
        self.rigid = None      # the full model's rigid-body basis, for the dense solver (see _rigid)
        if method == "dense":
            # state matrix (2n)^2 real, eigenvectors and work complex: ~40 bytes per entry
            check_dense_memory(40.0 * (2 * model.n) ** 2, f"the dense eigensolver on {model.n} coordinates",
                               "use a coarser mesh or method='projected'")
        self.tolerance = tolerance
        self.basis_size = basis_size
        self.basis_change = 0.0
        if method == "projected":
            self._prepare_projected()

    # coordinate groups of an unreduced model
    def _groups(self):
        m = self.model
        phys = np.arange(m.n_phys) if m.T is None else m.T
        kind = phys % DOFS_PER_NODE
        lateral = np.flatnonzero(np.isin(kind, (LAT_Y, LAT_Z, TILT_Y, TILT_Z)))
        return lateral, np.flatnonzero(kind == AXIAL), np.flatnonzero(kind == SPIN)

    def _decoupled(self) -> bool:
        m = self.model
        if m.T is not None and m.T.ndim != 1:
            return False
        lateral, axial, torsion = self._groups()
        for X in (m.M, m.K, m.C, self.G):
            for a, b in ((lateral, axial), (lateral, torsion), (axial, torsion)):
                if np.any(X[np.ix_(a, b)] != 0):
                    return False
        return True

    def _prepare_projected(self):
        m = self.model
        lateral, axial, torsion = self._groups()
        self.lateral = lateral
        # speed-independent axial and torsional modes, once (dense: exact; a Ritz basis of
        # undamped modes converges slowly for the heavily, non-proportionally damped torsion)
        self.fixed = []
        self.fixed_rigid = 0
        for group in (axial, torsion):
            sub = np.ix_(group, group)
            lam, vec = _first_order_eig(m.M[sub], m.C[sub], m.K[sub])
            lam, vec, n_rigid = _select_oscillatory(lam, vec, rigid_body_basis(m.K[sub], m.M[sub]), m.M[sub])
            self.fixed_rigid += n_rigid
            self.fixed.append((group, lam, vec))
        sub = np.ix_(lateral, lateral)
        self.lateral_group = _RitzGroup(m.M[sub], m.K[sub], m.C[sub], self.G[sub])

    def _lateral_eigenvalues(self, omega, size):
        """Lateral modes at ``omega`` in the Ritz basis of ``size``: (lam, reduced vectors, n_rigid, basis)."""
        return self.lateral_group.eigen(omega, size)

    def calibrate(self, max_spin_speed: float, n_modes: int, fresh: bool = False) -> float:
        """Pick the Ritz basis size: the smallest (doubling from n + 8) whose
        lowest ``n_modes`` eigenvalues at the highest speed differ from those of
        a basis twice as large by less than ``tolerance`` (relative). That
        difference, the error estimate of the chosen basis, is returned.
        ``fresh`` starts again from n + 8 (the cached basis vectors are reused)."""
        if self.method != "projected":
            return 0.0
        if fresh:
            self.basis_size = None
        omega = max(abs(max_spin_speed), ZERO_SPEED_EPS)
        n_lateral = self.lateral.size
        size = min(self.basis_size or n_modes + 8, n_lateral)
        # the doubled basis is needed at once: one sparse eigensolve for both
        self.lateral_group.basis(min(2 * size, n_lateral))
        lam, _, _, _ = self._lateral_eigenvalues(omega, size)
        change = 0.0
        while size < n_lateral:
            bigger = min(2 * size, n_lateral)
            lam2, _, _, _ = self._lateral_eigenvalues(omega, bigger)
            k = min(n_modes, lam.size, lam2.size)
            change = float(np.max(np.abs(lam2[:k] - lam[:k]) / np.abs(lam2[:k]))) if k else 0.0
            if change < self.tolerance:
                break
            size, lam, change = bigger, lam2, 0.0
        self.basis_size = size
        self.basis_change = change
        return change

    def solve(self, spin_speed: float, n_modes: int) -> ModeSet:
        m = self.model
        omega = spin_speed if abs(spin_speed) >= ZERO_SPEED_EPS else ZERO_SPEED_EPS
        if self.method == "dense":
            lam, vec, n_rigid = _select_oscillatory(*_first_order_eig(m.M, m.C + omega * self.G, m.K),
                                                    self._rigid(), m.M)
            lam, vec = lam[:n_modes], vec[:, :n_modes]
            accuracy = 0.0
        else:
            if self.basis_size is None:
                self.calibrate(spin_speed, n_modes)
            lam, vec, n_rigid = self._projected_modes(omega, n_modes)
            accuracy = self.basis_change
        shapes = m.to_physical(vec.T).T if m.T is not None else vec
        # normalize: unit peak, largest component real
        peak = np.argmax(np.abs(shapes), axis=0)
        shapes = shapes / shapes[peak, np.arange(shapes.shape[1])][None, :]
        return ModeSet(spin_speed, lam, shapes, classify_modes(m, shapes), accuracy, n_rigid)

    def _projected_modes(self, omega, n_modes):
        """The lowest ``n_modes`` of the lateral (at ``omega``), axial and torsional groups together,
        as generalized vectors; only the chosen ones are expanded to all coordinates."""
        lam_lat, red_lat, n_rigid, V_lat = self._lateral_eigenvalues(omega, self.basis_size)
        parts = [(self.lateral, lam_lat, red_lat, V_lat)] + [(g, lam, vec, None) for g, lam, vec in self.fixed]
        lam_all = np.concatenate([p[1] for p in parts])
        owner = np.concatenate([np.full(p[1].size, i) for i, p in enumerate(parts)])
        local = np.concatenate([np.arange(p[1].size) for p in parts])
        order = np.argsort(lam_all.imag)[:n_modes]
        vec = np.zeros((self.model.n, order.size), complex)
        for i, (group, _, red, V) in enumerate(parts):
            columns = np.flatnonzero(owner[order] == i)
            if columns.size:
                chosen = red[:, local[order[columns]]]
                vec[np.ix_(group, columns)] = chosen if V is None else V @ chosen
        return lam_all[order], vec, n_rigid + self.fixed_rigid

    def _rigid(self):
        if self.rigid is None:
            self.rigid = rigid_body_basis(self.model.K, self.model.M)
        return self.rigid


class _RitzGroup:
    """Damped modes of one decoupled coordinate group, M q'' + (C + omega G) q' + K q = 0, in the
    span of its lowest undamped non-spinning modes (M-orthonormal, so the reduced mass is I).
    The projections of K, C and G on the largest basis asked for so far are kept, and a
    smaller basis is their leading block (the basis columns are nested)."""

    def __init__(self, M, K, C, G):
        self.M, self.K, self.C, self.G = M, K, C, G
        self.size_max = M.shape[0]
        self.rigid = rigid_body_basis(K, M)
        self._V = None
        self._asked = 0          # the sparse solver gives at most size_max - 2: not asked again
        self._projected = None

    def basis(self, size):
        size = min(size, self.size_max)
        if size > self._asked:
            _, V = lowest_eigenpairs(self.K, self.M, n_modes=size, vectors=True)
            self._V, self._asked = V, size
            self._projected = (V.T @ self.K @ V, V.T @ self.C @ V, V.T @ self.G @ V, V.T @ self.M @ self.rigid)
        return self._V[:, :size]

    def eigen(self, omega, size):
        """(lam, reduced vectors, n_rigid, basis) of the ``size`` lowest-mode basis at ``omega``."""
        V = self.basis(size)
        size = V.shape[1]
        K_r, C_r, G_r, rigid_r = self._projected
        D = C_r[:size, :size] + omega * G_r[:size, :size]
        # rigid-body content of a Ritz vector is that of V @ vec
        lam, vec, n_rigid = _select_oscillatory(*_first_order_eig(np.eye(size), D, K_r[:size, :size]),
                                                rigid_r[:size], np.eye(size))
        return lam, vec, n_rigid, V


@with_single_threaded_blas
def damped_modes(model: StructuralModel, spin_speed: float = 0.0, n_modes: int = 10,
                 method: str = "auto") -> ModeSet:
    """The ``n_modes`` lowest oscillatory complex modes at ``spin_speed`` (rad/s)."""
    check_integer("n_modes", n_modes, low=1)
    return DampedModeSolver(model, method).solve(spin_speed, n_modes)


@with_single_threaded_blas
def undamped_frequencies(model: StructuralModel, n_modes: int) -> np.ndarray:
    """Lowest natural frequencies (Hz) of the undamped, non-spinning model (rigid modes = 0)."""
    w2 = lowest_eigenpairs(model.K, model.M, n_modes=min(n_modes, model.n))
    return np.sqrt(np.clip(w2, 0, None)) / (2 * np.pi)


# ----------------------------------------------------------------------------
# results object


@dataclass
class ModalResults(Results):
    """Modes of a BHA at one spin speed, with plots along the string.

    ``save(folder)`` writes ``modes.csv`` (the table), ``summary.json`` and ``mode_shapes.png``."""

    model: StructuralModel
    modes: ModeSet

    def tables(self) -> dict:
        rows = self.table()
        return {"modes": {key: [row[key] for row in rows] for key in ("mode", "frequency_hz", "damping_ratio", "whirl")}}

    def summary(self) -> dict:
        return {"spin_speed_rpm": self.modes.spin_speed * 30 / np.pi, "n_modes": len(self.frequency_hz)}

    def figures(self) -> dict:
        return {"mode_shapes": self.plot_mode_shapes().figure}

    @property
    def frequency_hz(self):
        return self.modes.frequency_hz

    @property
    def damping_ratio(self):
        return self.modes.damping_ratio

    @property
    def whirl(self):
        return self.modes.whirl

    def table(self) -> list[dict]:
        return [dict(mode=i + 1, frequency_hz=float(f), damping_ratio=float(z), whirl=str(w))
                for i, (f, z, w) in enumerate(zip(self.frequency_hz, self.damping_ratio, self.whirl))]

    def shape(self, mode: int) -> dict[str, np.ndarray]:
        """Physical shape of ``mode`` (1-based): y, z, axial, spin components along the BHA."""
        u = self.modes.shapes[:, mode - 1].reshape(self.model.n_nodes, DOFS_PER_NODE)
        return {"x_m": self.model.node_x, "y": u[:, LAT_Y], "z": u[:, LAT_Z], "axial": u[:, AXIAL],
                "spin": u[:, SPIN]}

    def plot_mode_shapes(self, modes=None, ax=None):
        """Mode shapes along the BHA (depth below the BHA top on the vertical axis)."""
        import matplotlib.pyplot as plt
        modes = list(modes) if modes is not None else list(range(1, min(6, len(self.frequency_hz)) + 1))
        if ax is None:
            _, ax = plt.subplots(figsize=(7, 6))
        for mode in modes:
            s = self.shape(mode)
            kind = self.whirl[mode - 1]
            if kind == "axial":
                values = s["axial"] * np.exp(-1j * np.angle(s["axial"][np.argmax(np.abs(s["axial"]))]))
            elif kind == "torsional":
                values = s["spin"] * np.exp(-1j * np.angle(s["spin"][np.argmax(np.abs(s["spin"]))]))
            else:  # lateral: the y component at the instant it peaks (whirling shapes are circular)
                component = s["y"] if np.max(np.abs(s["y"])) >= np.max(np.abs(s["z"])) else s["z"]
                values = component * np.exp(-1j * np.angle(component[np.argmax(np.abs(component))]))
            values = np.real(values)
            peak = np.max(np.abs(values)) or 1.0
            ax.plot(values / peak, s["x_m"], label=f"{mode}: {self.frequency_hz[mode - 1]:.4g} Hz {kind}")
        if self.model.bha is not None:
            for stab in self.model.bha.stabilizers:
                ax.axhline(self.model.node_x[self.model.node_of(stab.node) - 1], color="0.6", lw=0.8, ls=":")
        ax.invert_yaxis()
        ax.set_xlabel("normalized modal displacement (-)")
        ax.set_ylabel("depth below BHA top (m)")
        ax.set_title(f"Mode shapes at {self.modes.spin_speed * 30 / np.pi:.4g} rpm")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
        return ax


@with_single_threaded_blas
def modal_analysis(model: StructuralModel, spin_speed: float = 0.0, n_modes: int = 10,
                   method: str = "auto") -> ModalResults:
    """Frequencies, damping and mode shapes of ``model`` at ``spin_speed`` (rad/s)."""
    return ModalResults(model, damped_modes(model, spin_speed, n_modes, method))


# ----------------------------------------------------------------------------
# reduction


def _sym(A):
    return 0.5 * (A + A.T)


@with_single_threaded_blas
def _unit_peak_columns(V: np.ndarray) -> np.ndarray:
    """Scale basis columns to unit peak, so each modal coordinate is a physical
    amplitude (m or rad). Mass-normalized modes give coordinates ~sqrt(mass)
    times larger, and Drake's absolute-accuracy error control then takes ~6x
    more steps for the same physical accuracy (measured on the thesis BHA)."""
    peak = np.max(np.abs(V), axis=0)
    return V / np.where(peak > 0, peak, 1.0)


def modal_truncation(model: StructuralModel, n_modes: int, rigid_tol: float = 1e-6) -> StructuralModel:
    """Reduced model on the lowest ``n_modes`` undamped modes, always keeping every rigid-body mode."""
    n_modes = check_integer("n_modes", n_modes, low=1, high=model.n)
    w2, vec = sla.eigh(_sym(model.K), _sym(model.M))
    scale = max(abs(w2[-1]), 1e-300)
    # rigid-body modes: frequency below rigid_tol times the highest one
    n_rigid = int(np.sum(np.sqrt(np.clip(w2, 0, None)) < rigid_tol * np.sqrt(scale)))
    keep = max(n_modes, n_rigid)
    reduced = model.project(_unit_peak_columns(vec[:, :keep]), reduction="modal_truncation", n_rigid=n_rigid,
                            n_modes=keep)
    return reduced


@with_single_threaded_blas
def craig_bampton(model: StructuralModel, boundary_nodes, n_modes: int,
                  boundary_dofs=range(DOFS_PER_NODE)) -> StructuralModel:
    """Craig-Bampton reduction with ``boundary_nodes`` (description node numbers) kept physical.

    Every listed DOF of each boundary node stays a physical coordinate of the
    reduced model (so contact forces act on physical DOFs); the interior is
    represented by its ``n_modes`` lowest fixed-interface modes plus the static
    constraint modes.
    """
    n_modes = check_integer("n_modes", n_modes, low=0)
    if model.T is not None and model.T.ndim != 1:
        raise ParameterError("craig_bampton needs an unreduced model (T is a reduced basis)")
    phys = np.arange(model.n_phys) if model.T is None else model.T
    position = {int(p): i for i, p in enumerate(phys)}
    boundary = []
    for node in boundary_nodes:
        physical_node = model.node_of(int(node))
        for k in boundary_dofs:
            i = position.get(model.phys_dof(physical_node, k))
            if i is not None:
                boundary.append(i)
    boundary = np.array(sorted(set(boundary)), dtype=int)
    if boundary.size == 0:
        raise ParameterError("craig_bampton: no boundary DOFs (check boundary_nodes)")
    interior = np.setdiff1d(np.arange(model.n), boundary)
    K, M = _sym(model.K), _sym(model.M)
    K_ii, K_ib = K[np.ix_(interior, interior)], K[np.ix_(interior, boundary)]
    try:
        psi = -sla.solve(K_ii, K_ib, assume_a="sym")
    except (sla.LinAlgError, ValueError):
        raise ParameterError("craig_bampton: the interior is not restrained by the boundary nodes "
                             "(singular K_ii); add boundary nodes") from None
    n_modes = min(n_modes, interior.size)
    V = np.zeros((model.n, n_modes + boundary.size))
    if n_modes:
        _, phi = sla.eigh(K_ii, M[np.ix_(interior, interior)], subset_by_index=[0, n_modes - 1])
        V[interior, :n_modes] = _unit_peak_columns(phi)
    V[interior, n_modes:] = psi   # constraint modes: unit boundary motion already
    V[boundary, n_modes:] = np.eye(boundary.size)
    return model.project(V, reduction="craig_bampton", n_modes=n_modes, boundary_nodes=list(boundary_nodes),
                         n_boundary_dofs=int(boundary.size))


@with_single_threaded_blas
def frequency_errors(full: StructuralModel, reduced: StructuralModel, n_modes: int = 10,
                     skip_rigid: bool = True) -> dict:
    """Relative errors of the reduced model's lowest undamped frequencies."""
    f_full = undamped_frequencies(full, n_modes + 12)
    f_red = undamped_frequencies(reduced, min(n_modes + 12, reduced.n))
    if skip_rigid:  # rigid-body modes are numerically ~0 in both
        floor = 1e-4 * f_full.max()
        f_full, f_red = f_full[f_full > floor], f_red[f_red > floor]
    k = min(n_modes, f_full.size, f_red.size)
    error = (f_red[:k] - f_full[:k]) / f_full[:k]
    return {"full_hz": f_full[:k], "reduced_hz": f_red[:k], "relative_error": error,
            "max_abs_relative_error": float(np.max(np.abs(error)))}
