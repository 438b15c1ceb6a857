"""URDF export of the arm: links as solid rods with their inertias, the payload as a fixed
link at the load point, so that Pinocchio, RViz and Foxglove load the same arm whose
inverse dynamics :meth:`hydrolog.model.Arm.inverse_dynamics` computes (without friction)."""

from __future__ import annotations

from xml.sax.saxutils import quoteattr

import numpy as np

# a point payload still needs a positive inertia in most URDF consumers; this one is
# 1e-12 kg m^2 per kg, far below what a test at 1e-8 relative can see
_POINT_INERTIA = 1e-12


def _f(x) -> str:
    """A float as URDF wants it: plain decimal text with full precision."""
    return repr(float(x))


def _inertial(mass, com, ixx, iyy, izz):
    return (f'    <inertial>\n      <origin xyz="{_f(com[0])} {_f(com[1])} {_f(com[2])}" rpy="0 0 0"/>\n'
            f'      <mass value="{_f(mass)}"/>\n'
            f'      <inertia ixx="{_f(ixx)}" ixy="0" ixz="0" iyy="{_f(iyy)}" iyz="0" izz="{_f(izz)}"/>\n'
            f'    </inertial>\n')


def _visual(length, radius, rpy="0 1.5707963267948966 0"):
    return (f'    <visual>\n      <origin xyz="{_f(length / 2)} 0 0" rpy="{rpy}"/>\n'
            f'      <geometry><cylinder length="{_f(length)}" radius="{_f(radius)}"/></geometry>\n'
            f'    </visual>\n')


def rig_urdf(rig, load_mass: float = 0.0) -> str:
    """The URDF text of ``rig`` with a payload of ``load_mass`` kg at the load point."""
    arm = rig.arm
    L, m, r = arm.geom.lengths, arm.masses, arm.radii
    h = arm.geom.base_height
    names = rig.joint_names
    out = ['<?xml version="1.0"?>', f'<robot name={quoteattr(rig.name)}>', '  <link name="base"/>']
    # link 1: horizontal rod from the slew axis to joint 2, at the shoulder's height
    for i in range(4):
        Ia = m[i] * r[i] ** 2 / 2
        Ip = m[i] * (3 * r[i] ** 2 + L[i] ** 2) / 12
        com = (L[i] / 2, 0.0, h if i == 0 else 0.0)
        out.append(f'  <link name="link{i + 1}">\n' + _inertial(m[i], com, Ia, Ip, Ip)
                   + _visual(L[i], r[i]).replace(f'xyz="{_f(L[i] / 2)} 0 0"', f'xyz="{_f(com[0])} 0 {_f(com[2])}"')
                   + '  </link>')
    out.append('  <link name="payload">\n'
               + _inertial(float(load_mass), (0.0, 0.0, 0.0), *(3 * [max(load_mass, 1e-9) * _POINT_INERTIA]))
               + '  </link>')
    for i in range(4):
        parent = "base" if i == 0 else f"link{i}"
        if i == 0:
            origin, axis = "0 0 0", "0 0 1"
        elif i == 1:
            origin, axis = f"{_f(L[0])} 0 {_f(h)}", "0 -1 0"
        else:
            origin, axis = f"{_f(L[i - 1])} 0 0", "0 -1 0"
        jn = rig.joints[i]
        out.append(f'  <joint name={quoteattr(names[i])} type="revolute">\n'
                   f'    <parent link="{parent}"/>\n    <child link="link{i + 1}"/>\n'
                   f'    <origin xyz="{origin}" rpy="0 0 0"/>\n    <axis xyz="{axis}"/>\n'
                   f'    <limit lower="{_f(jn.q_min)}" upper="{_f(jn.q_max)}" effort="2000" velocity="2"/>\n'
                   '  </joint>')
    out.append(f'  <joint name="payload_fixed" type="fixed">\n    <parent link="link4"/>\n'
               f'    <child link="payload"/>\n    <origin xyz="{_f(arm.geom.load_distance)} 0 0" rpy="0 0 0"/>\n'
               '  </joint>')
    out.append('</robot>')
    return "\n".join(out) + "\n"
