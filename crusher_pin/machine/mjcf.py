"""Generate the crusher as a MuJoCo model (MJCF) from the parameters.

The same spanning tree as the URDF (:mod:`crusher_pin.urdf`): the same body and joint
names, hinge and slide joints with the URDF's limits, the same masses and centres of
mass. What MJCF needs differently:

- the mantle's free joint sits on a top-level body (MuJoCo allows free joints only
  there); ``base`` is a fixed body at the world origin, so the tree is the URDF's;
- each leg is closed on the mantle by an ``<equality><connect>`` between the sites
  ``leg{i}_top`` (the rod frame's origin) and ``leg{i}_anchor`` (a_i on the mantle),
  MuJoCo's soft ball-joint constraint (:data:`SOLREF`, :data:`SOLIMP`);
- one ``<motor>`` per slide joint, gear 1, force range ± the URDF's effort limit;
- the URDF's massless cross bodies and point-mass legs get :data:`REGULARISING_MASS`
  and :data:`REGULARISING_INERTIA`: MuJoCo refuses moving bodies whose mass or inertia is
  not above ``mjMINVAL`` = 1e-15 (``validation/mujoco_crosscheck.py`` measures the
  change they make to the task-space mass matrix);
- slide joints carry ``ref`` = the home leg length and the mantle body sits at the
  home pose, so MuJoCo's reference configuration ``qpos0`` is the closed home
  configuration and every joint position means what it means in Pinocchio (hinge
  angles [rad], leg length [m]);
- the elastic machine (docs/elasticity.md): a leg spring is a passive ``slide``
  ``leg{i}_spring`` with MuJoCo's own ``stiffness`` and ``damping`` between the drive body
  ``leg{i}_drive`` (its slide ``leg{i}_actuator`` carrying the drive's mass as ``armature``)
  and the rod; a compliant hinge is a body ``leg{i}_socket`` on the mantle with three
  sprung slides ``leg{i}_socket_{x,y,z}``, the loop closing on it.

Writing the file needs only the core dependencies; loading it needs the ``mujoco`` extra.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .files import MJCF_NAME  # noqa: F401 - re-exported: one name for the twin
from .model_text import _f, _vec, hinge_angles, meshes, write_model
from .parameters import HINGE_SOCKET_MASS, CrusherParameters, default_parameters
from .urdf import SPRING_TRAVEL

#: [s] time step: the closed loop's robust law needs h·|λ| < 2 with |λ| ≈ 5.7e4 1/s
TIMESTEP = 2e-5
#: Equality softness: time constant at MuJoCo's floor of two steps, critical damping, and
#: the largest impedance MuJoCo allows (mjMAXIMP = 0.9999) over the whole width.
SOLREF = (2 * TIMESTEP, 1.0)
SOLIMP = (0.9999, 0.9999, 0.001, 0.5, 2.0)
REGULARISING_MASS = 1e-15  # [kg] on the massless cross bodies: mjMINVAL, the least accepted
REGULARISING_INERTIA = 1e-15  # [kg·m²] each principal moment of bodies without one


def _camera(position: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(pos, xyaxes) of a MuJoCo camera at ``position`` looking at ``target``, z up."""
    f = (target - position) / np.linalg.norm(target - position)
    x = np.cross(f, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    return position, np.round(np.concatenate([x, np.cross(x, f)]), 12)


FEEDBACK_SITE = "mantle_frame"  # the implicit feedback's actuators act on the mantle here


def generate_mjcf(params: CrusherParameters | None = None, meshdir: str = "meshes",
                  timestep: float = TIMESTEP, feedback: bool = False) -> str:
    """The MJCF text of the crusher for the given parameters (meshes under ``meshdir``,
    relative to the file), integrated at ``timestep`` [s] (the loops' and the joint limits'
    time constant is two steps, MuJoCo's floor). ``feedback=True`` adds six velocity
    actuators ``fb1`` … ``fb6`` on the site ``mantle_frame`` (the mantle frame's origin):
    :func:`crusher_pin.sim.mujoco_plant.simulate_mujoco` with ``feedback="implicit"`` sets their
    directions and gains every step so that MuJoCo's implicit integrator carries the
    controller's stiff feedback."""
    p = params or default_parameters()
    if not (np.isfinite(timestep) and 1e-6 <= timestep <= 1e-2):
        from ..errors import ConfigurationError

        raise ConfigurationError(f"timestep = {timestep!r} s must be in [1e-6, 0.01] s")
    solref = (2 * timestep, 1.0)
    reg, ireg = _f(REGULARISING_MASS), _f(REGULARISING_INERTIA)
    travel = _f(SPRING_TRAVEL)
    lim = _f(p.cone_limit)
    eff = _f(p.effort_limit)
    home, lengths = p.home_pose, p.home_leg_lengths  # home is unrotated (docs/lagrange.md, Coordinates)
    ix, iy, iz = p.mantle_inertia
    if p.hinge_stiffness is None:
        inertial = (f'      <inertial pos="0 0 {_f(p.mantle_com_height)}" '
                    f'mass="{_f(p.mantle_mass)}" diaginertia="{_f(ix)} {_f(iy)} {_f(iz)}"/>')
    else:  # the mantle less its compliant sockets (CrusherParameters.mantle_body)
        m, com, inertia = p.mantle_body
        full = [inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1], inertia[0, 2],
                inertia[1, 2]]
        inertial = (f'      <inertial pos="{_vec(com)}" mass="{_f(m)}" '
                    f'fullinertia="{_vec(np.array(full))}"/>')
    cam_pos, cam_xy = _camera(np.array([1.1, -1.1, 0.85]), np.array([0.0, 0.0, 0.19]))
    out = [
        "<!-- robotic_crusher.xml: the crusher for MuJoCo, generated by crusher_pin.machine.mjcf from",
        "     crusher_pin/data/crusher.toml (`crusher-pin export --format mjcf`). Do not edit by",
        "     hand. Units: SI. Loops: <equality><connect>; see crusher_pin/machine/mjcf.py. -->",
        '<mujoco model="robotic_crusher">',
        # eulerseq XYZ (fixed axes) is URDF's rpy: the hinge frames are the URDF's own angles
        '  <compiler angle="radian" eulerseq="XYZ" inertiafromgeom="false" autolimits="true" '
        f'meshdir="{meshdir}"/>',
        f'  <option timestep="{_f(timestep)}" gravity="0 0 {_f(-p.gravity)}" '
        'integrator="implicitfast" solver="Newton" jacobian="dense" iterations="100" '
        'tolerance="1e-12" ls_tolerance="1e-6"/>',
        '  <size memory="4M"/>',
        '  <statistic center="0 0 0.25" extent="0.9"/>',
        '  <visual><global azimuth="135" elevation="-20"/></visual>',
        "  <default>",
        # joint limits as stiff as the loops (MuJoCo's default 0.02 s let a falling leg
        # overrun its stroke by 41 mm)
        f'    <joint damping="0" armature="0" frictionloss="0" solreflimit="{_vec(solref)}" '
        f'solimplimit="{_vec(SOLIMP)}"/>',
        '    <geom contype="0" conaffinity="0" group="1"/>',
        f'    <equality solref="{_vec(solref)}" solimp="{_vec(SOLIMP)}"/>',
        "  </default>",
        "  <asset>",
        '    <mesh name="mantle" file="mantle.obj"/>',
        '    <mesh name="concave" file="concave.obj"/>',
        '    <material name="steel" rgba="0.55 0.57 0.6 1"/>',
        '    <material name="manganese" rgba="0.75 0.45 0.2 1"/>',
        '    <material name="cylinder" rgba="0.15 0.3 0.6 1"/>',
        '    <material name="rod" rgba="0.85 0.85 0.85 1"/>',
        '    <material name="concave" rgba="0.55 0.57 0.6 0.35"/>',
        "  </asset>",
        "  <worldbody>",
        '    <light name="key" pos="1.5 -1.5 2.5" dir="-0.5 0.5 -1" directional="true"/>',
        f'    <camera name="machine" pos="{_vec(cam_pos)}" xyaxes="{_vec(cam_xy)}" fovy="40"/>',
        "",
        f'    <body name="mantle" pos="{_vec(home[:3])}">',
        '      <freejoint name="mantle_joint"/>',
        inertial,
        '      <geom name="mantle" type="mesh" mesh="mantle" material="manganese"/>',
    ]
    for i in range(1, 7):
        a = _vec(p.mantle_points[i - 1])
        if p.hinge_stiffness is None:
            out.append(f'      <site name="leg{i}_anchor" pos="{a}" size="0.012"/>')
            continue
        k, c = p.hinge_stiffness[i - 1], (p.hinge_damping or (0.0,) * 6)[i - 1]
        out += [f'      <body name="leg{i}_socket" pos="{a}">',  # three springs, one body
                f'        <inertial pos="0 0 0" mass="{_f(HINGE_SOCKET_MASS)}" '
                f'diaginertia="{ireg} {ireg} {ireg}"/>']
        out += [f'        <joint name="leg{i}_socket_{n}" type="slide" axis="{axis}" '
                f'stiffness="{_f(k)}" damping="{_f(c)}" springref="0" '
                f'range="-{travel} {travel}"/>'
                for n, axis in (("x", "1 0 0"), ("y", "0 1 0"), ("z", "0 0 1"))]
        out += [f'        <site name="leg{i}_anchor" size="0.012"/>', "      </body>"]
    out += [
        "    </body>",
        "",
        '    <body name="base">',
        f'      <geom name="base_ring" type="cylinder" size="{_f(p.base_ring_radius)} 0.02" '
        'pos="0 0 -0.02" material="steel"/>',
        '      <geom name="concave" type="mesh" mesh="concave" material="concave"/>',
    ]
    for i in range(1, 7):
        b, rpy, l0 = p.base_points[i - 1], hinge_angles(p)[i - 1], lengths[i - 1]
        out += [
            f"      <!-- leg {i}: universal hinge at b_{i}, cylinder, actuator, rod -->",
            f'      <body name="leg{i}_cross" pos="{_vec(b)}" euler="{_vec(rpy)}">',
            f'        <inertial pos="0 0 0" mass="{reg}" diaginertia="{ireg} {ireg} {ireg}"/>',
            f'        <joint name="leg{i}_hinge_x" type="hinge" axis="1 0 0" '
            f'range="-{lim} {lim}"/>',
            f'        <body name="leg{i}_cylinder">',
            f'          <inertial pos="0 0 {_f(p.cylinder_com)}" mass="{_f(p.cylinder_mass)}" '
            f'diaginertia="{ireg} {ireg} {ireg}"/>',
            f'          <joint name="leg{i}_hinge_y" type="hinge" axis="0 1 0" '
            f'range="-{lim} {lim}"/>',
            f'          <geom name="leg{i}_cylinder" type="cylinder" size="0.03 0.11" '
            'pos="0 0 0.11" material="cylinder"/>',
        ]
        rod = [
            f'            <inertial pos="0 0 {_f(-p.rod_com)}" mass="{_f(p.rod_mass)}" '
            f'diaginertia="{ireg} {ireg} {ireg}"/>',
            f'            <geom name="leg{i}_rod" type="cylinder" size="0.016 0.1" '
            'pos="0 0 -0.1" material="rod"/>',
            f'            <site name="leg{i}_top" size="0.01"/>',
        ]
        actuator = (f'joint name="leg{i}_actuator" type="slide" axis="0 0 1" ref="{_f(l0)}" '
                    f'range="{_f(p.stroke_min)} {_f(p.stroke_max)}"')
        if p.leg_stiffness is None:
            out += [f'          <body name="leg{i}_rod" pos="0 0 {_f(l0)}">', rod[0],
                    f'            <joint name="leg{i}_actuator" type="slide" axis="0 0 1" '
                    f'ref="{_f(l0)}" range="{_f(p.stroke_min)} {_f(p.stroke_max)}"/>',
                    *rod[1:], "          </body>"]
        else:  # the drive side (its mass as the drive's armature), the spring, the rod
            k, c = p.leg_stiffness[i - 1], (p.leg_damping or (0.0,) * 6)[i - 1]
            out += [f'          <body name="leg{i}_drive" pos="0 0 {_f(l0)}">',
                    f'            <inertial pos="0 0 0" mass="{reg}" '
                    f'diaginertia="{ireg} {ireg} {ireg}"/>',
                    f'            <{actuator} armature="{_f(p.drive_mass)}"/>',
                    f'            <body name="leg{i}_rod">',
                    f'            <joint name="leg{i}_spring" type="slide" axis="0 0 1" '
                    f'stiffness="{_f(k)}" damping="{_f(c)}" springref="0" '
                    f'range="-{travel} {travel}"/>',
                    *rod, "            </body>", "          </body>"]
        out += ["        </body>", "      </body>"]
    out += ["    </body>", "  </worldbody>", "", "  <equality>"]
    for i in range(1, 7):
        out.append(f'    <connect name="leg{i}_top" site1="leg{i}_top" site2="leg{i}_anchor"/>')
    out += ["  </equality>", "", "  <actuator>"]
    for i in range(1, 7):
        out.append(f'    <motor name="leg{i}" joint="leg{i}_actuator" gear="1" '
                   f'ctrlrange="-{eff} {eff}" forcerange="-{eff} {eff}"/>')
    if feedback:
        for i, gear in enumerate(np.eye(6), start=1):
            out.append(f'    <general name="fb{i}" site="{FEEDBACK_SITE}" gear="{_vec(gear)}" '
                       'gaintype="fixed" gainprm="0" biastype="affine" biasprm="0 0 0"/>')
    out += ["  </actuator>", "</mujoco>"]
    text = "\n".join(out) + "\n"
    if feedback:
        anchor = '      <site name="leg1_anchor"'
        text = text.replace(anchor, f'      <site name="{FEEDBACK_SITE}" size="0.005"/>\n'
                            + anchor, 1)
    return text


def export_mjcf(path: str | Path, params: CrusherParameters | None = None) -> list[Path]:
    """Write the MJCF to ``path`` and its meshes into ``meshes/`` beside it, each atomically;
    return the paths written. Raises :class:`~crusher_pin.errors.ResultError` (a
    :class:`CrusherError`) when ``path`` is a folder or cannot be written."""
    params = params or default_parameters()
    return write_model(path, generate_mjcf(params), meshes(params))
