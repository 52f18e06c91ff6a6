"""Conventions every model shares: axes, DOF order, signal layouts.

Axes and signs
--------------
* The string axis is **x, positive down-hole** (towards the bit). The lateral
  plane is (y, z). Node 1 is the top of the assembly; numbers grow towards the
  bit. Node numbers are 1-based everywhere a user sees them (files, CLIs,
  plots), as in the thesis ("node 6 stabilizer"); arrays are 0-based inside.
* Spin phi is the rotation about +x. Positive spin turns +y towards +z.
  Whirl speed Omega = (y*zdot - z*ydot) / r^2 has the same sign convention, so
  forward whirl has Omega * phidot > 0 and backward whirl Omega * phidot < 0.
* Tilts theta_y, theta_z are small rotations about y and z. For bending in
  the x-y plane theta_z = dv/dx; in the x-z plane theta_y = -dw/dx.

DOF order
---------
Six DOFs per node, in this order, global index ``6 * (node - 1) + k``::

    k = 0: u_x axial   1: u_y   2: u_z   3: theta_x spin   4: theta_y   5: theta_z

The same order is used for a *node wrench* (generalized force at a node):
``(Fx, Fy, Fz, Mx, My, Mz)``; Mx is the torque about the string axis.

Node kinematics
---------------
The 8-vector a contact or bit reads from a node, in this order:
``(y, z, ydot, zdot, phi, phidot, x, xdot)``. The first six are what a
lateral contact needs; the last two carry the axial motion for axial friction
and bit-rock interaction.

Mode names
----------
Every hybrid system names its modes (``get_modes(context) -> {label: name}``, the
event log, CSV columns) from one set, the same words in every subsystem:

* ``sliding_positive`` / ``sliding_negative``: slipping, the sliding velocity along
  the positive / negative sense of the DOF or contact direction the system
  documents (torsional stick: spin phidot, positive = forward rotation; wireline
  tool string: axial, positive = down-hole, i.e. running in; borehole contact:
  the contact point's slip V_rel);
* ``stuck``: no relative motion, the static friction holds (bit stuck, string stuck);
* ``rolling``: contact without slip at a rolling contact (V_rel = 0);
* ``free``: no contact; ``contact``: in contact through a regularized law;
* ``on_bottom`` / ``off_bottom``: the bit touching / lifted off the rock.

The integer codes in the abstract state are each system's own; the names are
what tests, analyses and files compare.

Vocabulary
----------
* ``<Model>Params``: the frozen, validated parameter dataclass of a system
  (``TopDriveParams``, ``PdcBitParams``), never ``*Parameters``.
* ``<X>Scenario``: everything one run needs (SI); ``scenario.with_changes(...)``
  returns a changed copy (every scenario and the BHA description).
* ``build_<x>(scenario) -> <X>Diagram``: the built Drake diagram and handles to its
  systems; ``run_<x>(scenario, ...) -> results`` builds and simulates.
* ``Wellbore``: the description of the hole (:mod:`downhole_dynamics.wellbore`:
  survey + cross-section; :class:`downhole_dynamics.bha.GaugeWellbore`: one diameter
  and the wall stiffness), ``[wellbore]`` in scenario files. ``BoreholeContact`` is
  the contact law with its wall.
* A system's mode label is its name where it owns one mode (``tool_string``), else
  the contact's name (``bit_spin``, ``bit``, ``stator``, ``stabilizer_node6``).
"""

AXIAL, LAT_Y, LAT_Z, SPIN, TILT_Y, TILT_Z = range(6)
DOFS_PER_NODE = 6
DOF_NAMES = ("axial", "y", "z", "spin", "tilt_y", "tilt_z")

NODE_WRENCH_FIELDS = ("fx", "fy", "fz", "mx", "my", "mz")
NODE_KINEMATICS_FIELDS = ("y", "z", "ydot", "zdot", "phi", "phidot", "x", "xdot")

# position of each kinematics field: (dof index within the node, derivative order)
NODE_KINEMATICS_SOURCE = (
    (LAT_Y, 0), (LAT_Z, 0), (LAT_Y, 1), (LAT_Z, 1), (SPIN, 0), (SPIN, 1), (AXIAL, 0), (AXIAL, 1),
)


def dof_index(node: int, dof: int) -> int:
    """Global 0-based DOF index of ``dof`` (0..5) at 1-based ``node``."""
    return DOFS_PER_NODE * (node - 1) + dof
