"""The lumped 3-mass, 6-DOF-per-mass drillstring (thesis section 6.2, eqs. 54-101; digest 2.3, 3.3-3.4).

Three rigid lumps on springs, each with the six DOFs of
:mod:`downhole_dynamics.conventions` (axial x down-hole, lateral y and z,
spin phi about +x, tilts theta_y, theta_z):

1. ``pipe``: the drill pipe with the upper stabilizer (M_dp, J_dp, I_dp),
   tied to ground by the drill pipe's axial, lateral and tilt springs and
   driven in spin by the rotary table through the pipe's torsional spring
   (that spring is the :class:`systems.top_drive.TopDrive`'s, the torque
   arrives on ``drive_torque``); the static load W0 pushes it down
   (``hook_load``);
2. ``bha``: the first half of the collars, carrying the eccentricity: a
   rotating force ``e m_BHA phidot^2 (cos phi, sin phi)`` (eqs. 84-86) and
   the eccentric inertia J_e = m_BHA e^2 on its spin (eq. 63);
3. ``bit``: the second half of the collars with the bit and the lower
   stabilizer; the bit-rock wrench arrives on ``bit_wrench``.

Neighbouring lumps are coupled by the BHA springs and dampers (axial,
lateral, tilt, torsion; Table 3 with the code's values). Mud damps every
spin (C_f) and every tilt (C_fz, the code's use of Table 3's "mud axial
damping"). Each lump has a borehole contact of its own radius and clearance
(``wrench_<lump>`` in, ``kinematics_<lump>`` out).

::

    LumpedDrillstring
      inputs:  drive_torque (torque) from TopDrive, hook_load (force) from TopDrive,
               bit_wrench (fx, fy, fz, mx, my, mz) from the bit,
               torque_capacity (forward, backward) from the bit,
               wrench_pipe, wrench_bha, wrench_bit (fx, fy, fz, mx, my, mz) from the contacts,
               rolling_active (one 0/1 per lump) from the contacts
      outputs: kinematics_pipe, kinematics_bha, kinematics_bit (y, z, ydot, zdot, phi, phidot, x, xdot)
               string_top (angle, speed)  of the pipe's spin (what the pipe spring drives)
               spin_mode (direction)       bit slip direction +1 / 0 / -1 (TorsionalStick)
               bit_torque (torque)         rock torque against the bit's spin (reaction while stuck)
               rolling_force (pipe, bha, bit)  lambda of each contact (trial force when not rolling)
               energy (kinetic, potential, dissipation_rate, imbalance_power)
               state (q: 18, v: 18), lump-major, conventions DOF order
               full_state (the continuous state: state, then a hosted drive's table states)

Fused build (``fused_contacts`` = the three BoreholeContacts, ``bit`` = StribeckBitParams;
what ``build_lumped_drillstring`` builds by default): the string computes the contacts'
wrenches itself from their mode codes (inputs ``contact_mode_<lump>``, which also say who rolls:
no ``wrench_<lump>`` or ``rolling_active`` inputs) by calling each contact's ``wrench``, and
hosts the Stribeck bit: its on_bottom / off_bottom mode (witnesses ``LeavesBottomGuard``,
``LandsGuard``) and its laws on Python floats (no ``bit_wrench`` / ``torque_capacity`` inputs;
outputs ``bit_wrench`` and ``bit_loads`` as StribeckBit's). One Python derivative callback per
evaluation instead of seven, the same numbers (tests/test_drillstring_lumped.py). With numba
installed that callback runs a compiled loop (``compiled``, systems/lumped_kernels.py) whenever no
constraint is held and every contact is free or sliding, bit for bit the Python path's floats. Modes:
``bit_spin`` and ``bit``. The fused path uses the friction each contact was built with and the
bit's ``applied_load`` from its params (neither is a Context parameter there: a sweep over mu
or W0 builds a diagram per value).

Hosted top drive (``drive`` = TopDriveParams; the fused build's default, ``host_drive``): the
table's (angle, speed, speed-error integral) are this system's continuous states 36-38 (misc
states: the diagram's state holds the same numbers as with a TopDrive system, in another order),
its laws TopDrive's (``pipe_torques``, ``table_rates``, ``motor_torque``), its operating point
(set speed, W0) a numeric parameter (``set_operating_point``, ``set_table`` as TopDrive's); no
``drive_torque`` / ``hook_load`` inputs; outputs ``rotary_table``, ``drive_torque``, ``motor`` and
``pipe_energy`` (TopDrive's ``energy``), and ``logged`` (every logged port of the string in one
vector: ``LumpedDrillstringDiagram.split_logged``). The drive-torque chain (a TopDrive output
reading this system's ``string_top``: two Python callbacks per evaluation) is gone; the same
floats, steps and events as with the TopDrive system (tests/test_drillstring_lumped.py).

Exact constraints, solved together in one small KKT system
(``M a = f + G^T lambda``, ``G a = b``, M diagonal):

* a rolling contact on lump k (issue-3 interface, like TimoshenkoBHA): row
  ``[-z/r, y/r, R]`` on (ydot, zdot, phidot) of lump k,
  ``b = Omega rdot - beta V_rel``;
* the bit stuck (:class:`systems.torsional_stick.TorsionalStick`): row on
  the bit's spin, ``b = 0``.

Thesis quirks kept as switches (parameters): ``contact_torque_sign = -1``
is the code's ``T_z = -sign(phidot) F_t R`` (digest C.10), under which the
contact friction torque drives the spin in forward sliding; with it a
contact must not roll (``allow_rolling = False`` on the contacts), as for the
rotor-stator's thesis sign. The imbalance is the thesis's prescribed force:
it does work on the lateral motion that the spin does not pay for; that
power is the ``imbalance_power`` output, so energy budgets can close.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import math

import numpy as np
from pydrake.common.value import Value
from pydrake.systems.framework import (BasicVector, ContinuousStateIndex, EventStatus, LeafSystem, NumericParameterIndex,
                                       UnrestrictedUpdateEvent, ValueProducer,
                                       WitnessFunctionDirection)

from downhole_dynamics.conventions import (AXIAL, DOFS_PER_NODE, LAT_Y, LAT_Z, NODE_KINEMATICS_FIELDS, NODE_WRENCH_FIELDS,
                                           SPIN, TILT_Y, TILT_Z)
from downhole_dynamics.guards import require_finite
from downhole_dynamics.validation import ParameterError, check_choice, check_nonnegative, check_positive
from downhole_dynamics.bit_rock import StribeckBitParams
from downhole_dynamics.systems._bit_base import CONTACT_NAMES, OFF_BOTTOM, ON_BOTTOM
from downhole_dynamics.systems.borehole_contact import FREE, ROLLING, BoreholeContact
from downhole_dynamics.systems.stribeck_bit import StribeckBit
from downhole_dynamics.systems.top_drive import (DriveOperatingPoint, TopDriveParams, motor_torque, pipe_torques,
                                                  table_rates)
from downhole_dynamics.systems.torsional_stick import SLIDING_NEGATIVE, SLIDING_POSITIVE, STUCK, TorsionalStick

__all__ = ["LumpedDrillstring", "LumpedDrillstringParams", "LUMPS", "COMPILED_AVAILABLE"]

#: numba installed: the fused build then runs its compiled derivative (systems/lumped_kernels.py,
#: imported at the first such build, so that importing this module does not import numba)
COMPILED_AVAILABLE = importlib.util.find_spec("numba") is not None

LUMPS = ("pipe", "bha", "bit")
N_LUMPS = 3
N_DOF = N_LUMPS * DOFS_PER_NODE


@dataclasses.dataclass(frozen=True)
class LumpedDrillstringParams:
    """Masses, inertias, springs and dampers of the 3-mass model (SI).

    Per lump (pipe, bha, bit): ``masses`` (kg), ``polar_inertias`` (kg m^2,
    the BHA's includes J_e), ``transverse_inertias`` (kg m^2).
    ``pipe_*``: drill pipe to ground, on the pipe lump. ``bha_*``: each of
    the two couplings pipe-bha and bha-bit. Torsion of the pipe is the top
    drive's spring, not here.
    """

    masses: tuple
    polar_inertias: tuple
    transverse_inertias: tuple
    pipe_axial_stiffness: float        # K_z,dp, N/m
    pipe_lateral_stiffness: float      # K_xy,dp, N/m
    pipe_tilt_stiffness: float         # K_phixy,dp, N m/rad
    pipe_axial_damping: float          # C_z,dp, N s/m
    pipe_lateral_damping: float        # C_xy,dp, N s/m
    bha_axial_stiffness: float         # K_z,BHA, N/m
    bha_lateral_stiffness: float       # K_xy,BHA, N/m
    bha_tilt_stiffness: float          # K_phixy,BHA, N m/rad
    bha_torsional_stiffness: float     # K_phiz,BHA, N m/rad
    bha_axial_damping: float           # C_z,BHA, N s/m
    bha_lateral_damping: float         # C_xy,BHA, N s/m
    spin_damping: float                # C_f (mud), N m s/rad, on every lump's spin
    tilt_damping: float                # C_fz, N m s/rad, on every lump's tilts
    eccentricity: float = 0.0          # e, m: imbalance e m_BHA on the bha lump
    contact_torque_sign: float = 1.0   # +1 physical; -1 the code's (contacts must not roll)

    def __post_init__(self):
        for name in ("masses", "polar_inertias", "transverse_inertias"):
            values = tuple(getattr(self, name))
            object.__setattr__(self, name, values)
            if len(values) != N_LUMPS:
                raise ParameterError(f"lumped.{name}: give {N_LUMPS} values (pipe, bha, bit), got {len(values)}")
            unit = "kg" if name == "masses" else "kg m^2"
            for lump, value in zip(LUMPS, values):
                check_positive(f"lumped.{name}[{lump}]", value, unit)
        for name, unit in (("pipe_axial_stiffness", "N/m"), ("pipe_lateral_stiffness", "N/m"),
                           ("pipe_tilt_stiffness", "N m/rad"), ("pipe_axial_damping", "N s/m"),
                           ("pipe_lateral_damping", "N s/m"), ("bha_axial_stiffness", "N/m"),
                           ("bha_lateral_stiffness", "N/m"), ("bha_tilt_stiffness", "N m/rad"),
                           ("bha_torsional_stiffness", "N m/rad"), ("bha_axial_damping", "N s/m"),
                           ("bha_lateral_damping", "N s/m"), ("spin_damping", "N m s/rad"),
                           ("tilt_damping", "N m s/rad"), ("eccentricity", "m")):
            check_nonnegative(f"lumped.{name}", getattr(self, name), unit)
        check_choice("lumped.contact_torque_sign", self.contact_torque_sign, (1.0, -1.0))

    @property
    def unbalance(self) -> float:
        """e m_BHA (kg m), eq. 86."""
        return self.eccentricity * self.masses[1]

    def imbalance_orbit(self, omega: float) -> np.ndarray:
        """Complex amplitudes (3,) of y + i z of the three lumps (pipe, bha, bit) on the steady
        orbit the imbalance drives at spin speed ``omega`` with nothing touching:
        (K - omega^2 M + i omega C)^-1 of the lateral chain applied to e m_BHA omega^2 on the
        bha lump, phase 0 when the BHA's spin angle is 0 (eqs. 84-86)."""
        M, K, C = self.matrices()
        y = [_index(k, LAT_Y) for k in range(N_LUMPS)]
        force = np.zeros(N_LUMPS, dtype=complex)
        force[1] = self.unbalance * omega ** 2
        return np.linalg.solve(K[np.ix_(y, y)] - omega ** 2 * np.diag(M[y]) + 1j * omega * C[np.ix_(y, y)], force)

    def matrices(self):
        """(M diagonal (18,), K (18, 18), C (18, 18)) in lump-major conventions order."""
        M = np.zeros(N_DOF)
        for k in range(N_LUMPS):
            base = DOFS_PER_NODE * k
            M[base + AXIAL] = M[base + LAT_Y] = M[base + LAT_Z] = self.masses[k]
            M[base + SPIN] = self.polar_inertias[k]
            M[base + TILT_Y] = M[base + TILT_Z] = self.transverse_inertias[k]
        K, C = np.zeros((N_DOF, N_DOF)), np.zeros((N_DOF, N_DOF))

        def ground(matrix, lump, dof, value):
            i = DOFS_PER_NODE * lump + dof
            matrix[i, i] += value

        def couple(matrix, dof, value):
            for upper in (0, 1):
                i, j = DOFS_PER_NODE * upper + dof, DOFS_PER_NODE * (upper + 1) + dof
                matrix[i, i] += value
                matrix[j, j] += value
                matrix[i, j] -= value
                matrix[j, i] -= value

        ground(K, 0, AXIAL, self.pipe_axial_stiffness)
        ground(C, 0, AXIAL, self.pipe_axial_damping)
        for dof in (LAT_Y, LAT_Z):
            ground(K, 0, dof, self.pipe_lateral_stiffness)
            ground(C, 0, dof, self.pipe_lateral_damping)
            couple(K, dof, self.bha_lateral_stiffness)
            couple(C, dof, self.bha_lateral_damping)
        for dof in (TILT_Y, TILT_Z):
            ground(K, 0, dof, self.pipe_tilt_stiffness)
            couple(K, dof, self.bha_tilt_stiffness)
            for lump in range(N_LUMPS):
                ground(C, lump, dof, self.tilt_damping)
        couple(K, AXIAL, self.bha_axial_stiffness)
        couple(C, AXIAL, self.bha_axial_damping)
        couple(K, SPIN, self.bha_torsional_stiffness)
        for lump in range(N_LUMPS):
            ground(C, lump, SPIN, self.spin_damping)
        return M, K, C


def _index(lump: int, dof: int) -> int:
    return DOFS_PER_NODE * lump + dof


# indices in q used on every evaluation (module constants: no call per use)
_PIPE_AXIAL, _PIPE_SPIN = _index(0, AXIAL), _index(0, SPIN)
_BHA_Y, _BHA_Z, _BHA_SPIN = _index(1, LAT_Y), _index(1, LAT_Z), _index(1, SPIN)
_BIT_BASE, _BIT_AXIAL, _BIT_SPIN = _index(2, 0), _index(2, AXIAL), _index(2, SPIN)
# a hosted drive's table states, after (q, v)
_TABLE_ANGLE, _TABLE_SPEED, _TABLE_INTEGRAL = 2 * N_DOF, 2 * N_DOF + 1, 2 * N_DOF + 2

# (dof, derivative order) of each node-kinematics field
_KINEMATICS = ((LAT_Y, 0), (LAT_Z, 0), (LAT_Y, 1), (LAT_Z, 1), (SPIN, 0), (SPIN, 1), (AXIAL, 0), (AXIAL, 1))


class LumpedDrillstring(DriveOperatingPoint, LeafSystem):
    __doc__ = __doc__

    BIT_SPIN_INDEX = N_DOF + _index(2, SPIN)   # bit phidot in the continuous state (q, v)

    def __init__(self, params: LumpedDrillstringParams, *, contact_radii=(None, None, None),
                 rolling_drift_rate: float = 200.0, label: str = "bit_spin", fused_contacts=(),
                 bit: StribeckBitParams | None = None, bit_label: str = "bit", compiled: bool | None = None,
                 drive: TopDriveParams | None = None):
        super().__init__()
        if not isinstance(params, LumpedDrillstringParams):
            raise ParameterError("params: expected a LumpedDrillstringParams")
        contact_radii = tuple(contact_radii)
        if len(contact_radii) != N_LUMPS:
            raise ParameterError(f"contact_radii: give {N_LUMPS} values (pipe, bha, bit; None: no rolling)")
        fused_contacts = tuple(fused_contacts)
        if fused_contacts and len(fused_contacts) != N_LUMPS:
            raise ParameterError(f"fused_contacts: give {N_LUMPS} contacts (pipe, bha, bit) or none")
        for contact in fused_contacts:
            if not callable(getattr(contact, "wrench", None)):
                raise ParameterError(f"fused contact {contact!r} has no wrench(...) method")
        if bit is not None and not isinstance(bit, StribeckBitParams):
            raise ParameterError("bit: expected a StribeckBitParams (or None: the bit is its own system)")
        if drive is not None and not isinstance(drive, TopDriveParams):
            raise ParameterError("drive: expected a TopDriveParams (or None: the top drive is its own system)")
        self.params = params
        self._radii = [None if r is None else check_positive(f"contact radius of the {lump}", r, "m")
                       for lump, r in zip(LUMPS, contact_radii)]
        self._rolling_lumps = [k for k, r in enumerate(self._radii) if r is not None]
        self._beta = check_nonnegative("rolling_drift_rate", rolling_drift_rate, "1/s")
        M, K, C = params.matrices()
        self._M, self._K, self._C = M, K, C
        self._M_inv = 1.0 / M
        self._minus_KC = -np.hstack([K, C])      # f = -(K q + C v) in one product on the state
        self._sign = float(params.contact_torque_sign)
        self._unbalance = params.unbalance
        # the top drive: its own system (ports drive_torque, hook_load), or hosted here (drive = its
        # params): the table's (angle, speed, speed-error integral) are this system's misc states
        # 36-38, its laws TopDrive's (pipe_torques, table_rates, motor_torque), its operating point
        # (set speed, W0) a numeric parameter as TopDrive's
        self.drive_params = drive
        n_table = 0 if drive is None else 3
        self._ones = np.ones(2 * N_DOF + n_table)   # the sum of xdot as one product (finiteness check)
        self.DeclareContinuousState(BasicVector(np.concatenate([np.zeros(2 * N_DOF), [0.0, drive.speed, 0.0]])
                                                if drive is not None else np.zeros(2 * N_DOF)), N_DOF, N_DOF, n_table)
        if drive is None:
            self.drive_torque_port = self.DeclareVectorInputPort("drive_torque", 1)
            self.hook_load_port = self.DeclareVectorInputPort("hook_load", 1)
        else:
            self.drive_torque_port = self.hook_load_port = None
            self._drive_gains = drive.gains
            self._drive_controlled = drive.controller != "constant_speed"
            self._operating_index = self.DeclareNumericParameter(BasicVector([drive.speed, drive.hook_load]))
        # fused contacts: the string computes their wrenches from their modes, one port per contact
        # wired to its mode_code (a Multiplexer between would make them depend on time: its output
        # depends on all sources, and a cache entry on it was recomputed at every evaluation)
        self._fused = [contact.wrench for contact in fused_contacts]
        self.contact_mode_ports = ([self.DeclareVectorInputPort(f"contact_mode_{lump}", 1) for lump in LUMPS]
                                   if self._fused else [])
        self.wrench_ports = ([] if self._fused else
                             [self.DeclareVectorInputPort(f"wrench_{lump}", 6) for lump in LUMPS])
        self.rolling_active_port = (self.DeclareVectorInputPort("rolling_active", len(self._rolling_lumps))
                                    if self._rolling_lumps and not self._fused else None)
        # the bit: its own system (ports), or hosted here (bit = its params)
        self.bit_params = bit
        self.bit_label = bit_label
        self._mode_dicts = {}       # step_report's modes by (spin direction, bit contact)
        if bit is None:
            self.bit_wrench_port = self.DeclareVectorInputPort("bit_wrench", 6)
            self.capacity_port = self.DeclareVectorInputPort("torque_capacity", 2)
            capacity = lambda c: self.capacity_port.Eval(c)      # noqa: E731
        else:
            self.bit_wrench_port = self.capacity_port = None
            self._tan_tilt = math.tan(bit.tilt)
            self._static_mu = bit.friction.static_coefficient
            threshold = bit.threshold_speed
            self._cut_floor = threshold if math.isfinite(threshold) else 1.0   # as StribeckBitParams.depth_of_cut
            # (a Value[float], read back as the int code: copied in C++, see TorsionalStick's float_storage)
            self.bit_contact_index = self.DeclareAbstractState(Value[float](float(ON_BOTTOM)))
            capacity = self._bit_capacity
        self.stick = TorsionalStick(self, label, speed=lambda c: c.get_continuous_state_vector()[self.BIT_SPIN_INDEX],
                                    holding_torque=self.holding_torque, capacity=capacity,
                                    speed_index=self.BIT_SPIN_INDEX, float_storage=True)
        # time as well as state: after a step Drake's RK5 rejects, the retry's first stage must not
        # read the rejected step's last stage from a state-only cache (see TimoshenkoBHA)
        state_only = {self.xc_ticket(), self.time_ticket()}
        for k, lump in enumerate(LUMPS):
            self.DeclareVectorOutputPort(f"kinematics_{lump}", 8, self._make_kinematics(k),
                                         prerequisites_of_calc=state_only)
        self.DeclareVectorOutputPort("string_top", 2, self._calc_top, prerequisites_of_calc=state_only)
        self.DeclareVectorOutputPort("spin_mode", 1, lambda c, o: o.SetFromVector([self.stick.direction(c)]),
                                     prerequisites_of_calc={self.abstract_state_ticket(self.stick.mode_index)})
        self.DeclareVectorOutputPort("bit_torque", 1, self._calc_bit_torque,
                                     prerequisites_of_calc={self.all_sources_ticket()})
        if self._rolling_lumps:
            self.DeclareVectorOutputPort("rolling_force", len(self._rolling_lumps), self._calc_rolling_force,
                                         prerequisites_of_calc={self.all_sources_ticket()})
        self.DeclareVectorOutputPort("energy", 4, self._calc_energy, prerequisites_of_calc=state_only)
        # the whole continuous state (C++: no Python callback), what the contacts' MatrixGains read
        self.DeclareStateOutputPort("full_state", ContinuousStateIndex(0))
        if drive is None:
            self.DeclareStateOutputPort("state", ContinuousStateIndex(0))
        else:     # the string's (q, v) without the table (logs only)
            self.DeclareVectorOutputPort("state", 2 * N_DOF, lambda c, o: o.SetFromVector(self._string_state(c)),
                                         prerequisites_of_calc=state_only)
        self.output_fields = {f"kinematics_{lump}": NODE_KINEMATICS_FIELDS for lump in LUMPS}
        self.output_fields.update({
            "string_top": ("angle", "speed"), "spin_mode": ("direction",), "bit_torque": ("torque",),
            "rolling_force": tuple(LUMPS[k] for k in self._rolling_lumps),
            "energy": ("kinetic", "potential", "dissipation_rate", "imbalance_power"),
            "state": tuple(f"q{i}" for i in range(N_DOF)) + tuple(f"v{i}" for i in range(N_DOF)),
        })
        self.output_fields["full_state"] = self.output_fields["state"] + (
            () if drive is None else ("table_angle", "table_speed", "speed_error_integral"))
        if drive is not None:      # TopDrive's ports (its ``energy`` is ``pipe_energy`` here)
            operating = self.numeric_parameter_ticket(NumericParameterIndex(self._operating_index))
            self.DeclareVectorOutputPort("rotary_table", 2, self._calc_table, prerequisites_of_calc=state_only)
            self.DeclareVectorOutputPort("drive_torque", 1,
                                         lambda c, o: o.SetAtIndex(0, self._pipe(c, self._string_top(c))[1]),
                                         prerequisites_of_calc=state_only)
            self.DeclareVectorOutputPort("motor", 2, self._calc_motor, prerequisites_of_calc=state_only | {operating})
            self.DeclareVectorOutputPort("pipe_energy", 3, self._calc_pipe_energy, prerequisites_of_calc=state_only)
            self.output_fields.update({"rotary_table": ("angle", "speed"), "drive_torque": ("torque",),
                                       "motor": ("torque", "power"),
                                       "pipe_energy": ("spring", "table_kinetic", "dissipation_rate")})
        if bit is not None:
            # the bit's wrench and loads once per context for its three ports (bit_wrench, bit_loads,
            # bit_torque: logged together, each computed them before)
            self._bit_cache = self.DeclareCacheEntry(
                "hosted bit loads", ValueProducer(allocate=lambda: Value[object](np.zeros(6 + len(StribeckBit.LOAD_FIELDS))),
                                                  calc=lambda c, v: v.set_value(self._bit_results(c))),
                prerequisites_of_calc={self.all_sources_ticket()})
            cached = {self._bit_cache.ticket()}
            self.DeclareVectorOutputPort("bit_wrench", 6, lambda c, o: o.SetFromVector(self._bit_cache.Eval(c)[:6]),
                                         prerequisites_of_calc=cached)
            self.DeclareVectorOutputPort("bit_loads", len(StribeckBit.LOAD_FIELDS),
                                         lambda c, o: o.SetFromVector(self._bit_cache.Eval(c)[6:]),
                                         prerequisites_of_calc=cached)
            self.output_fields["bit_wrench"] = NODE_WRENCH_FIELDS
            self.output_fields["bit_loads"] = StribeckBit.LOAD_FIELDS
            falls = WitnessFunctionDirection.kPositiveThenNonPositive
            self._leaves_bottom = self.MakeWitnessFunction(
                f"{bit_label}: leaves the bottom (LeavesBottomGuard)", falls, self.bit_penetration,
                UnrestrictedUpdateEvent(lambda c, e, s: self._set_bit_contact(s, OFF_BOTTOM)))
            self._lands = self.MakeWitnessFunction(
                f"{bit_label}: lands on the bottom (LandsGuard)", falls, lambda c: -self.bit_penetration(c),
                UnrestrictedUpdateEvent(lambda c, e, s: self._set_bit_contact(s, ON_BOTTOM)))
            self.DeclareInitializationUnrestrictedUpdateEvent(self._initialize_bit)
        self.logged_ports = ()
        if drive is not None and bit is not None:
            # every logged port of the string in one vector (``logged``: one callback per sample
            # instead of thirteen; LumpedDrillstringDiagram.split_logged names its columns back)
            self.logged_ports = (tuple(f"kinematics_{lump}" for lump in LUMPS) +
                                 ("energy", "bit_torque", "spin_mode", "bit_loads", "bit_wrench", "drive_torque",
                                  "rotary_table", "pipe_energy", "motor", "state"))
            self._kinematics_index = [_index(k, dof) + order * N_DOF for k in range(N_LUMPS)
                                      for dof, order in _KINEMATICS]
            self.DeclareVectorOutputPort("logged", sum(len(self.output_fields[name]) for name in self.logged_ports),
                                         self._calc_logged, prerequisites_of_calc={self.all_sources_ticket()})
        # the compiled derivative (systems/lumped_kernels.py): the fused build with the hosted bit and
        # BoreholeContacts, when numba is installed; ``compiled=False`` keeps the Python path
        kernel_fits = (bool(self._fused) and bit is not None and all(isinstance(c, BoreholeContact)
                                                                      for c in fused_contacts)
                       and (drive is None or not self._drive_controlled))
        if compiled and not (kernel_fits and COMPILED_AVAILABLE):
            raise ParameterError("compiled = True needs numba and the fused build (BoreholeContacts, bit = its params; "
                                 "a hosted drive at constant speed)")
        self.compiled = (kernel_fits and COMPILED_AVAILABLE) if compiled is None else bool(compiled)
        if kernel_fits and COMPILED_AVAILABLE:      # (also when built with compiled=False: a test switches)
            from downhole_dynamics.systems.lumped_kernels import fused_derivatives_kernel, pack_parameters
            self._kernel = fused_derivatives_kernel
            self._kernel_args = (pack_parameters(
                np.array([[c.params.contact_radius, c.params.clearance, c.params.wall_stiffness,
                           c.params.contact_damping, c.params.friction.mu_static, c.params.friction.mu_kinetic,
                           c.params.friction.stribeck_decay] for c in fused_contacts]),
                np.array([bit.formation_stiffness, bit.surface_amplitude, float(bit.lobes), bit.radius, bit.rop_gain,
                          bit.applied_load, bit.rop_offset, self._cut_floor, self._tan_tilt, bit.friction.mu0,
                          bit.friction.alpha, bit.friction.beta, bit.friction.gamma, bit.friction.nu,
                          float(("sign", "tanh", "atan").index(bit.friction.regularization))]),
                self._M_inv, self._unbalance, self._sign,
                # the hosted drive's pipe (kT, cT, damping to the table: 1.0), none: the torque is an input
                [] if drive is None else [drive.pipe_stiffness, drive.pipe_damping,
                                          float(drive.damping_reference == "relative")]), self._minus_KC)
            self._xdot = np.empty(2 * N_DOF + n_table)
        # the kernel's inputs that change only at events or with the operating point (contact modes,
        # spin direction, bit on bottom, a hosted drive's W0) in one cache entry: one read per
        # evaluation instead of four (mode codes are abstract state: a rejected step cannot leave
        # them stale; CONTRIBUTING's time rule is for state outputs)
        self._kernel_inputs = None
        if kernel_fits and COMPILED_AVAILABLE:
            needs = {self.abstract_state_ticket(self.stick.mode_index), self.abstract_state_ticket(self.bit_contact_index)}
            needs |= {port.ticket() for port in self.contact_mode_ports}
            if drive is not None:
                needs.add(self.numeric_parameter_ticket(NumericParameterIndex(self._operating_index)))
            self._kernel_inputs = self.DeclareCacheEntry(
                "compiled derivative's mode inputs",
                ValueProducer(allocate=lambda: Value[object](()), calc=lambda c, v: v.set_value(self._mode_inputs(c))),
                prerequisites_of_calc=needs)

    # ------------------------------------------------------------------ mechanics
    def _qv(self, context):
        x = self._string_state(context)
        return x[:N_DOF], x[N_DOF:]

    @staticmethod
    def _string_state(context) -> np.ndarray:
        """(q, v) of the 18 DOFs (36,), a copy (without a hosted drive's table states)."""
        return context.get_continuous_state_vector().CopyToVector()[:2 * N_DOF]

    def _imbalance(self, q, v):
        """(Fy, Fz) of the eccentricity on the bha lump (eqs. 84-86)."""
        unbalance = self._unbalance
        if unbalance == 0.0:
            return 0.0, 0.0
        phi, phidot = float(q[_index(1, SPIN)]), float(v[_index(1, SPIN)])
        force = unbalance * phidot * phidot
        return force * math.cos(phi), force * math.sin(phi)

    def _contact_modes(self, context):
        """The fused contacts' mode codes as ints (None without fused contacts)."""
        if not self._fused:
            return None
        return [int(port.EvalBasicVector(context).GetAtIndex(0)) for port in self.contact_mode_ports]

    def _forces(self, context, x, held: bool, modes=None):
        """(generalized forces (18,), the state as Python floats) at state ``x`` (36,).
        ``held``: the bit's kinetic torque is replaced by the stick row; ``modes``: the fused
        contacts' mode codes."""
        values = x.tolist()            # Python floats: scalar math on them is several times cheaper
        return self._minus_KC @ x + np.array(self._loads(context, values, held, modes)), values

    def _loads(self, context, values, held: bool, modes=None, direction=None):
        """The external loads g (list of 18 floats: drive, hook load, bit, contacts, imbalance)
        at the state ``values`` (36 Python floats); f = g - (K q + C v). ``direction``: the
        stick's mode when the caller has read it."""
        g = [0.0] * N_DOF              # the loads, summed as floats (a numpy scalar += costs ~10x more)
        if self.drive_params is None:
            g[_PIPE_AXIAL] = self.hook_load_port.EvalBasicVector(context).GetAtIndex(0)
            g[_PIPE_SPIN] = self.drive_torque_port.EvalBasicVector(context).GetAtIndex(0)
        else:
            g[_PIPE_AXIAL] = self.hook_load(context)
            g[_PIPE_SPIN] = self._pipe(context, (values[_PIPE_SPIN], values[N_DOF + _PIPE_SPIN]))[1]
        bit = (self.bit_wrench_port.EvalBasicVector(context).value().tolist() if self.bit_params is None
               else self._bit_wrench(context, values, direction))
        if bit is not None:
            for i in range(6):
                if i != SPIN or not held:
                    g[_BIT_BASE + i] += bit[i]
        sign = self._sign
        if self._fused:
            for k, (wrench, mode) in enumerate(zip(self._fused, modes)):
                if mode == FREE:
                    continue
                base = DOFS_PER_NODE * k
                w = wrench(values[base + LAT_Y], values[base + LAT_Z], values[N_DOF + base + LAT_Y],
                           values[N_DOF + base + LAT_Z], values[N_DOF + base + SPIN], values[N_DOF + base + AXIAL],
                           mode)
                if w is not None:
                    g[base] += w[0]
                    g[base + 1] += w[1]
                    g[base + 2] += w[2]
                    g[base + 3] += sign * w[3]
                    g[base + 4] += w[4]
                    g[base + 5] += w[5]
        else:
            for k, port in enumerate(self.wrench_ports):
                if port.HasValue(context):
                    w = port.EvalBasicVector(context).value().tolist()
                    base = DOFS_PER_NODE * k
                    for i in range(6):
                        g[base + i] += sign * w[i] if i == SPIN else w[i]
        if self._unbalance != 0.0:
            phi, phidot = values[_BHA_SPIN], values[N_DOF + _BHA_SPIN]
            force = self._unbalance * phidot * phidot
            g[_BHA_Y] += force * math.cos(phi)
            g[_BHA_Z] += force * math.sin(phi)
        return g

    def _mode_inputs(self, context) -> np.ndarray:
        """(the contacts' mode codes, spin direction, bit on bottom 1/0, a hosted drive's W0 or 0):
        the compiled derivative's inputs that change only at events or with the operating point."""
        return np.array([port.EvalBasicVector(context).GetAtIndex(0) for port in self.contact_mode_ports] +
                        [float(self.stick.direction(context)), float(self.bit_contact(context) == ON_BOTTOM),
                         self.hook_load(context) if self.drive_params is not None else 0.0])

    def _rolling_entry(self, k, values):
        """(y, z and spin indices' coefficients (-z/r, y/r, R), right-hand side) of lump k's
        no-slip constraint, None where r = 0."""
        base = DOFS_PER_NODE * k
        y, z = values[base + LAT_Y], values[base + LAT_Z]
        yd, zd, phid = values[N_DOF + base + LAT_Y], values[N_DOF + base + LAT_Z], values[N_DOF + base + SPIN]
        r = math.hypot(y, z)
        if r == 0.0:
            return None
        whirl = (y * zd - z * yd) / (r * r)
        rdot = (y * yd + z * zd) / r
        v_rel = self._radii[k] * phid + whirl * r
        return (-z / r, y / r, self._radii[k]), whirl * rdot - self._beta * v_rel

    def _active(self, context, modes=None):
        if self._fused:
            modes = self._contact_modes(context) if modes is None else modes
            return [modes[k] == ROLLING for k in self._rolling_lumps]
        if self.rolling_active_port is None or not self.rolling_active_port.HasValue(context):
            return [False] * len(self._rolling_lumps)
        return [value > 0.5 for value in self.rolling_active_port.Eval(context)]

    def solve(self, context, *, stuck: bool, rolling=None, trial: int | None = None):
        """(acceleration (18,), {constraint: multiplier}) with the chosen constraints.

        ``rolling``: which rolling contacts hold (default: the active ones);
        ``trial``: index of one more rolling contact to hold (its trial force).
        Multipliers: ``("rolling", j)`` for contact j, ``"stick"`` for the bit.
        """
        return self._solve(context, self._string_state(context), stuck, rolling, trial)[:2]

    def _solve(self, context, x, stuck, rolling=None, trial=None, forces=None):
        """``forces``: (modes, f, values) of this context when already computed (trial solves)."""
        if forces is None:
            modes = self._contact_modes(context)
            f, values = self._forces(context, x, stuck, modes)
        else:
            modes, f, values = forces
        free = self._M_inv * f
        if rolling is not None:
            active = list(rolling)
        elif self._rolling_lumps:
            active = self._active(context, modes)
        else:
            active = []
        if trial is not None:
            active[trial] = True
        rows, rhs, kinds = [], [], []
        for j, k in enumerate(self._rolling_lumps):
            if active[j]:
                entry = self._rolling_entry(k, values)
                if entry is not None:
                    row = np.zeros(N_DOF)
                    row[[_index(k, LAT_Y), _index(k, LAT_Z), _index(k, SPIN)]] = entry[0]
                    rows.append(row)
                    rhs.append(entry[1])
                    kinds.append(("rolling", j))
        if stuck:
            if not rows:          # the stick alone: one row on the bit's spin, lambda in closed form
                i = _BIT_SPIN
                lam = -free[i] * self._M[i]
                accel = free.copy()
                accel[i] = 0.0
                return accel, {"stick": lam}, values
            row = np.zeros(N_DOF)
            row[_index(2, SPIN)] = 1.0
            rows.append(row)
            rhs.append(0.0)
            kinds.append("stick")
        if not rows:
            return free, {}, values
        if len(rows) == 1:        # one row (a trial, or one contact rolling): lambda in closed form
            row = rows[0]
            Minv_row = self._M_inv * row
            lam = (rhs[0] - row @ free) / (row @ Minv_row)
            return free + Minv_row * lam, {kinds[0]: lam}, values
        G = np.array(rows)
        Minv_Gt = self._M_inv[:, None] * G.T
        lam = np.linalg.solve(G @ Minv_Gt, np.array(rhs) - G @ free)
        return free + Minv_Gt @ lam, dict(zip(kinds, lam)), values

    def holding_torque(self, context) -> float:
        """Torque the rock must resist to keep the bit at rest (the stick multiplier, negated)."""
        return -float(self.solve(context, stuck=True)[1]["stick"])

    def DoCalcTimeDerivatives(self, context, derivatives):
        if self.compiled:
            # free or sliding contacts and the bit slipping: the compiled loop (the same floats);
            # anything else (or a non-finite result) takes the Python path below. The state and the
            # modes are read as views (no copy): the loop only reads them.
            xdot = self._xdot
            inputs = self._kernel_inputs.Eval(context)
            if self.drive_params is None:      # a TopDrive system: its torque and W0 are inputs
                inputs = inputs.copy()
                inputs[5] = self.hook_load_port.EvalBasicVector(context).GetAtIndex(0)
                drive = self.drive_torque_port.EvalBasicVector(context).GetAtIndex(0)
            else:                 # the hosted drive: the kernel computes the pipe torque from the table's state
                drive = 0.0
            total = self._kernel(context.get_continuous_state_vector().value(), inputs, drive, *self._kernel_args, xdot)
            if math.isfinite(total):
                derivatives.SetFromVector(xdot)
                return
        direction = self.stick.direction(context)
        stuck = direction == STUCK
        x = self._string_state(context)
        modes = self._contact_modes(context)
        if not stuck and (modes is None or ROLLING not in modes) and not (
                self._rolling_lumps and not self._fused and any(self._active(context))):
            # nothing held (the common case): _solve's sums without its constraint bookkeeping
            # (the same floats: (M^-1 K) x in one product rounds differently and moves event times)
            f = self._minus_KC @ x + np.array(self._loads(context, x.tolist(), False, modes, direction))
            xdot = np.concatenate([x[N_DOF:], self._M_inv * f])
        else:
            accel, _, _ = self._solve(context, x, stuck)
            xdot = np.concatenate([x[N_DOF:], accel])
        if self.drive_params is not None:
            xdot = np.concatenate([xdot, self._table_rates(context, x)])
        if stuck:
            xdot[_index(2, SPIN)] = xdot[self.BIT_SPIN_INDEX] = 0.0
        if not math.isfinite(self._ones @ xdot):     # the sum: NaN/inf if any entry is (one BLAS call)
            require_finite(self, context, xdot)
        derivatives.SetFromVector(xdot)

    def DoGetWitnessFunctions(self, context):
        witnesses = self.stick.witnesses(context)
        if self.bit_params is not None:
            witnesses = witnesses + [self._leaves_bottom if self.bit_contact(context) == ON_BOTTOM else self._lands]
        return witnesses

    def get_modes(self, context) -> dict:
        modes = self.stick.get_modes(context)
        if self.bit_params is not None:
            modes[self.bit_label] = CONTACT_NAMES[self.bit_contact(context)]
        return modes

    def guard_values(self, context) -> dict:
        """The active witness functions' values by guard name (crossing prediction, saltation)."""
        values = self.stick.guard_values(context)
        if self.bit_params is not None:
            depth = self.bit_penetration(context)
            values.update({"LeavesBottomGuard": depth} if self.bit_contact(context) == ON_BOTTOM
                          else {"LandsGuard": -depth})
        return values

    def step_report(self, context, guards: bool = True) -> tuple[dict, dict | None, None]:
        """(get_modes, guard_values or None without ``guards``, no step hint) in one call
        (simulate() protocol ``StepReport``); the modes dict is built once per mode pair: read it,
        never change it."""
        bit = self.bit_contact(context) if self.bit_params is not None else None
        direction = self.stick.direction(context)
        key = (direction, bit)
        modes = self._mode_dicts.get(key)
        if modes is None:
            modes = self._mode_dicts[key] = self.get_modes(context)
        if not guards:
            return modes, None, None
        if direction == STUCK or bit is None:
            return modes, self.guard_values(context), None
        # slipping with the hosted bit (every step of a run without a stick): guard_values'
        # entries from the modes read above and one state handle
        x = context.get_continuous_state_vector()
        speed = x.GetAtIndex(self.BIT_SPIN_INDEX)
        p = self.bit_params
        depth = x.GetAtIndex(_BIT_AXIAL) - p.surface_amplitude * math.sin(p.lobes * x.GetAtIndex(_BIT_SPIN))
        return modes, ({"SlipStopsGuard": speed if direction == SLIDING_POSITIVE else -speed,
                        "LeavesBottomGuard": depth} if bit == ON_BOTTOM else
                       {"SlipStopsGuard": speed if direction == SLIDING_POSITIVE else -speed,
                        "LandsGuard": -depth}), None

    # ------------------------------------------------------------------ hosted bit
    # The StribeckBit's laws (systems/stribeck_bit.py) on Python floats, for bit = params.
    def bit_contact(self, context) -> int:
        return int(context.get_abstract_state(self.bit_contact_index).get_value())

    def set_bit_contact(self, context, name: str) -> None:
        context.get_mutable_abstract_state(self.bit_contact_index).set_value(
            float({v: k for k, v in CONTACT_NAMES.items()}[name]))

    def _set_bit_contact(self, state, mode):
        state.get_mutable_abstract_state(self.bit_contact_index).set_value(float(mode))

    def bit_penetration(self, context) -> float:
        """x - S(phi) of the bit lump (m): > 0 on bottom."""
        # (a witness: evaluated at both ends of every step; GetAtIndex at module-constant indices)
        x = context.get_continuous_state_vector()
        p = self.bit_params
        return x.GetAtIndex(_BIT_AXIAL) - p.surface_amplitude * math.sin(p.lobes * x.GetAtIndex(_BIT_SPIN))

    def _initialize_bit(self, context, state):
        self._set_bit_contact(state, ON_BOTTOM if self.bit_penetration(context) > 0.0 else OFF_BOTTOM)
        return EventStatus.Succeeded()

    def _bit_wob_tob(self, context, values, direction=None):
        """(wob, tob, rop, depth of cut, surface) of the hosted bit (StribeckBit.evaluate)."""
        p = self.bit_params
        phi, speed = values[_BIT_SPIN], values[N_DOF + _BIT_SPIN]
        surface = p.surface_amplitude * math.sin(p.lobes * phi)
        if self.bit_contact(context) == OFF_BOTTOM:
            return 0.0, 0.0, 0.0, 0.0, surface
        wob = p.formation_stiffness * (values[_BIT_AXIAL] - surface)
        if direction is None:
            direction = self.stick.direction(context)
        rop = depth = 0.0
        if direction == SLIDING_POSITIVE:
            rop = max(p.rop_gain * p.applied_load * math.sqrt(max(speed, 0.0)) + p.rop_offset, 0.0)
            depth = 2.0 * math.pi * rop / max(speed, self._cut_floor) if rop > 0.0 else 0.0
            tob = wob * p.radius * (p.friction.coefficient(speed) + math.sqrt(depth / p.radius))
        elif direction == SLIDING_NEGATIVE:
            tob = -wob * p.radius * p.friction.coefficient(-speed)
        else:
            tob = 0.0                  # stuck: the stick row holds the spin
        return wob, tob, rop, depth, surface

    def _bit_wrench(self, context, values, direction=None):
        wob, tob = self._bit_wob_tob(context, values, direction)[:2]
        if wob == 0.0 and tob == 0.0:
            return None
        lateral = wob * self._tan_tilt
        phi = values[_BIT_SPIN]
        return (-wob, -lateral * math.cos(phi), -lateral * math.sin(phi), -tob, 0.0, 0.0)

    def _bit_results(self, context):
        """[wrench (6), wob, tob, rop, depth_of_cut, surface, power]: StribeckBit's two ports."""
        values = context.get_continuous_state_vector().CopyToVector().tolist()
        wob, tob, rop, depth, surface = self._bit_wob_tob(context, values)
        wrench = self._bit_wrench(context, values) or (0.0,) * 6
        power = wob * values[N_DOF + _index(2, AXIAL)] + tob * values[N_DOF + _index(2, SPIN)]
        return np.array(list(wrench) + [wob, tob, rop, depth, surface, power])

    def _bit_capacity(self, context):
        """WOB a mu_static both ways (StribeckBit.capacity); zero off bottom."""
        if self.bit_contact(context) == OFF_BOTTOM:
            return 0.0, 0.0
        values = context.get_continuous_state_vector().CopyToVector().tolist()
        hold = max(self._bit_wob_tob(context, values)[0], 0.0) * self.bit_params.radius * self._static_mu
        return hold, hold

    # ------------------------------------------------------------------ outputs
    def _make_kinematics(self, k):
        index = [_index(k, dof) + order * N_DOF for dof, order in _KINEMATICS]

        def calc(context, output):
            x = context.get_continuous_state_vector().CopyToVector()
            output.SetFromVector(x[index])
        return calc

    @staticmethod
    def kinematics_matrix(lump: str, width: int = 2 * N_DOF) -> np.ndarray:
        """(8, width) selection: ``kinematics_<lump>`` = this @ full_state (for a C++ MatrixGain);
        ``width``: the string's number of continuous states (39 with a hosted drive)."""
        check_choice("lump", lump, LUMPS)
        k = LUMPS.index(lump)
        matrix = np.zeros((8, width))
        for row, (dof, order) in enumerate(_KINEMATICS):
            matrix[row, _index(k, dof) + order * N_DOF] = 1.0
        return matrix

    def _calc_top(self, context, output):
        # two SetAtIndex of GetAtIndex floats: SetFromVector of a list costs ~30 us here (measured)
        x = context.get_continuous_state_vector()
        output.SetAtIndex(0, x.GetAtIndex(_index(0, SPIN)))
        output.SetAtIndex(1, x.GetAtIndex(N_DOF + _index(0, SPIN)))

    # ------------------------------------------------------------------ hosted top drive
    # TopDrive's laws (systems/top_drive.py) on the table's states 36-38 (drive = its params).
    @staticmethod
    def _string_top(context) -> tuple[float, float]:
        """(angle, speed) of the pipe's spin: what the pipe spring drives (``string_top``)."""
        x = context.get_continuous_state_vector()
        return x.GetAtIndex(_PIPE_SPIN), x.GetAtIndex(N_DOF + _PIPE_SPIN)

    def _pipe(self, context, top) -> tuple[float, float, float]:
        """(spring windup, torque on the string top, torque on the table) of the hosted drive's
        pipe, the string top at ``top`` (angle, speed): TopDrive's, the same floats."""
        x = context.get_continuous_state_vector()
        return pipe_torques(self.drive_params, x.GetAtIndex(_TABLE_ANGLE), x.GetAtIndex(_TABLE_SPEED), top[0], top[1])

    def _table_rates(self, context, x) -> tuple[float, float, float]:
        """d/dt (table angle, speed, speed-error integral) of the hosted drive (TopDrive's);
        ``x`` the string's (q, v)."""
        state = context.get_continuous_state_vector()
        speed = state.GetAtIndex(_TABLE_SPEED)
        if not self._drive_controlled:
            return speed, 0.0, 0.0
        on_table = self._pipe(context, (x[_PIPE_SPIN], x[N_DOF + _PIPE_SPIN]))[2]
        return table_rates(self.drive_params, self._drive_gains, speed, state.GetAtIndex(_TABLE_INTEGRAL), on_table,
                           self.set_speed(context))

    def set_table(self, context, angle: float, speed: float | None = None, integral: float = 0.0) -> None:
        """Initial table angle (rad), speed (rad/s, default the set speed) and PI integral of the
        hosted drive (TopDrive.set_table)."""
        speed = self.set_speed(context) if speed is None else speed
        state = context.get_mutable_continuous_state_vector()
        for index, value in ((_TABLE_ANGLE, angle), (_TABLE_SPEED, speed), (_TABLE_INTEGRAL, integral)):
            state.SetAtIndex(index, value)

    def hook_load(self, context) -> float:
        """W0 (N) on the pipe lump: the hosted drive's operating point, else the ``hook_load`` input."""
        if self.drive_params is None:
            return self.hook_load_port.EvalBasicVector(context).GetAtIndex(0)
        return context.get_numeric_parameter(self._operating_index).GetAtIndex(1)

    def _calc_table(self, context, output):
        x = context.get_continuous_state_vector()
        output.SetAtIndex(0, x.GetAtIndex(_TABLE_ANGLE))
        output.SetAtIndex(1, x.GetAtIndex(_TABLE_SPEED))

    def _motor(self, context, top) -> tuple[float, float]:
        """(motor torque, power) of the hosted drive, the string top at ``top`` (TopDrive's motor)."""
        x = context.get_continuous_state_vector()
        speed, on_table = x.GetAtIndex(_TABLE_SPEED), self._pipe(context, top)[2]
        if self._drive_controlled:
            torque = motor_torque(self.drive_params, self._drive_gains, speed, x.GetAtIndex(_TABLE_INTEGRAL), on_table,
                                  self.set_speed(context))[0]
        else:
            torque = on_table             # kinematic table: the motor supplies whatever the pipe takes
        return torque, torque * speed

    def _pipe_energy(self, context, top) -> tuple[float, float, float]:
        """(spring, table_kinetic, dissipation_rate) of the hosted drive's pipe (TopDrive's energy)."""
        windup = self._pipe(context, top)[0]
        speed = context.get_continuous_state_vector().GetAtIndex(_TABLE_SPEED)
        p = self.drive_params
        slip = speed - top[1] if p.damping_reference == "relative" else top[1]
        kinetic = 0.5 * p.table_inertia * speed ** 2 if self._drive_controlled else 0.0
        return 0.5 * p.pipe_stiffness * windup ** 2, kinetic, p.pipe_damping * slip ** 2

    def _calc_motor(self, context, output):
        for i, value in enumerate(self._motor(context, self._string_top(context))):
            output.SetAtIndex(i, value)

    def _calc_pipe_energy(self, context, output):
        for i, value in enumerate(self._pipe_energy(context, self._string_top(context))):
            output.SetAtIndex(i, value)

    def _calc_bit_torque(self, context, output):
        # (SetAtIndex: SetFromVector of a list costs a few us per call more; logged ports)
        output.SetAtIndex(0, self._bit_torque(context))

    def _bit_torque(self, context) -> float:
        """The rock torque against the bit's spin (the reaction while stuck)."""
        if self.stick.is_stuck(context):
            return self.holding_torque(context)
        if self.bit_params is None:
            return -self.bit_wrench_port.Eval(context)[3]
        return -self._bit_cache.Eval(context)[3]

    def _calc_rolling_force(self, context, output):
        stuck = self.stick.is_stuck(context)
        modes = self._contact_modes(context)
        active = self._active(context, modes)
        x = self._string_state(context)
        f, values = self._forces(context, x, stuck, modes)     # once: the trials share the loads
        out = np.zeros(len(self._rolling_lumps))
        if not stuck and not any(active):
            # nothing held (the common case, logged every sample): each trial is _solve's one-row
            # closed form, the same floats without its bookkeeping
            free = self._M_inv * f
            for j, k in enumerate(self._rolling_lumps):
                entry = self._rolling_entry(k, values)
                if entry is not None:
                    row = np.zeros(N_DOF)
                    base = DOFS_PER_NODE * k
                    row[base + LAT_Y], row[base + LAT_Z], row[base + SPIN] = entry[0]
                    out[j] = (entry[1] - row @ free) / (row @ (self._M_inv * row))
            output.SetFromVector(out)
            return
        forces = (modes, f, values)
        held = self._solve(context, x, stuck, forces=forces)[1]
        for j in range(len(self._rolling_lumps)):
            if active[j]:
                out[j] = held.get(("rolling", j), 0.0)
            else:
                out[j] = self._solve(context, x, stuck, trial=j, forces=forces)[1].get(("rolling", j), 0.0)
        output.SetFromVector(out)

    def _calc_energy(self, context, output):
        output.SetFromVector(self._energy(*self._qv(context)))

    def _energy(self, q, v) -> np.ndarray:
        """(kinetic, potential, dissipation_rate, imbalance_power) at (q, v)."""
        fy, fz = self._imbalance(q, v)
        imbalance_power = fy * v[_index(1, LAT_Y)] + fz * v[_index(1, LAT_Z)]
        # (an array converts faster than a list)
        return np.array([0.5 * v @ (self._M * v), 0.5 * q @ (self._K @ q), v @ (self._C @ v), imbalance_power])

    def _calc_logged(self, context, output):
        """Every port of ``logged_ports`` in one vector, from one state read (each port's own
        values: the same helpers; one callback per logged sample instead of thirteen)."""
        x = context.get_continuous_state_vector().CopyToVector()
        q, v = x[:N_DOF], x[N_DOF:2 * N_DOF]
        bit = self._bit_cache.Eval(context)
        top = (x[_PIPE_SPIN], x[N_DOF + _PIPE_SPIN])
        output.SetFromVector(np.concatenate([
            x[self._kinematics_index], self._energy(q, v),
            (self._bit_torque(context), float(self.stick.direction(context))), bit[6:], bit[:6],
            (self._pipe(context, top)[1], x[_TABLE_ANGLE], x[_TABLE_SPEED]), self._pipe_energy(context, top),
            self._motor(context, top), x[:2 * N_DOF]]))

    # ------------------------------------------------------------------ conveniences
    def set_state(self, context, q, v) -> None:
        """The 18 DOFs' positions and velocities (a hosted drive's table states are kept)."""
        x = context.get_mutable_continuous_state_vector()
        values = np.concatenate([np.asarray(q, float), np.asarray(v, float)])
        if x.size() == values.size:
            x.SetFromVector(values)
        else:
            x.SetFromVector(np.concatenate([values, x.CopyToVector()[2 * N_DOF:]]))

    @staticmethod
    def dof(lump: str, dof: int) -> int:
        """Index in q (or v) of ``dof`` (conventions) of lump ``lump`` (pipe, bha, bit)."""
        check_choice("lump", lump, LUMPS)
        return _index(LUMPS.index(lump), dof)

