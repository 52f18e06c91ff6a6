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
