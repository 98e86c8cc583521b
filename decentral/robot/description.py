"""The composed Husky + Panda description, as one URDF both simulators are built from.

The Husky part is ours (a box chassis and four wheels from :mod:`decentral.robot.spec`);
the Panda part is example-robot-data's, fingers dropped, bolted on at ``ARM_MOUNT_XYZ``.
"""

from __future__ import annotations

import functools
import xml.etree.ElementTree as ET
from pathlib import Path

from decentral.robot import spec
from decentral.robot.panda import panda_urdf_tree


def _box_inertia(mass: float, size: tuple[float, float, float]) -> tuple[float, float, float]:
    x, y, z = size
    return (mass * (y * y + z * z) / 12, mass * (x * x + z * z) / 12, mass * (x * x + y * y) / 12)


def _cylinder_inertia(mass: float, radius: float, length: float) -> tuple[float, float, float]:
    # axis along the wheel's y axis after the rpy rotation below; URDF inertia is in link frame
    side = mass * (3 * radius * radius + length * length) / 12
    return (side, mass * radius * radius / 2, side)


def _xyz(values) -> str:
    return " ".join(repr(float(v)) for v in values)


def _link(
    name: str, mass: float, inertia, geometry: ET.Element | None, origin="0 0 0", rpy="0 0 0"
):
    link = ET.Element("link", name=name)
    if mass > 0:
        inertial = ET.SubElement(link, "inertial")
        ET.SubElement(inertial, "origin", xyz=origin, rpy="0 0 0")
        ET.SubElement(inertial, "mass", value=repr(mass))
        ixx, iyy, izz = inertia
        ET.SubElement(
            inertial,
            "inertia",
            ixx=repr(ixx),
            iyy=repr(iyy),
            izz=repr(izz),
            ixy="0",
            ixz="0",
            iyz="0",
        )
    if geometry is not None:
        for tag in ("visual", "collision"):
            element = ET.SubElement(link, tag)
            ET.SubElement(element, "origin", xyz=origin, rpy=rpy)
            holder = ET.SubElement(element, "geometry")
            holder.append(geometry)
    return link


def _fixed_joint(name: str, parent: str, child: str, xyz) -> ET.Element:
    joint = ET.Element("joint", name=name, type="fixed")
    ET.SubElement(joint, "origin", xyz=_xyz(xyz), rpy="0 0 0")
    ET.SubElement(joint, "parent", link=parent)
    ET.SubElement(joint, "child", link=child)
    return joint


def _husky_elements() -> list[ET.Element]:
    chassis_z = spec.ARM_MOUNT_XYZ[2] - spec.CHASSIS_SIZE[2] / 2  # chassis top = arm mount
    box = ET.Element("box", size=_xyz(spec.CHASSIS_SIZE))
    elements = [
        ET.Element("link", name=spec.ROOT_LINK),
        _link(
            spec.BASE_LINK,
            spec.CHASSIS_MASS,
            _box_inertia(spec.CHASSIS_MASS, spec.CHASSIS_SIZE),
            box,
            origin=_xyz((0, 0, chassis_z)),
        ),
        _fixed_joint(
            "base_footprint_joint", spec.ROOT_LINK, spec.BASE_LINK, (0, 0, spec.BASE_LINK_HEIGHT)
        ),
    ]
    for side_x, fx in (("front", 1), ("rear", -1)):
        for side_y, fy in (("left", 1), ("right", -1)):
            name = f"{side_x}_{side_y}_wheel"
            cylinder = ET.Element(
                "cylinder", radius=repr(spec.WHEEL_RADIUS), length=repr(spec.WHEEL_WIDTH)
            )
            inertia = _cylinder_inertia(spec.WHEEL_MASS, spec.WHEEL_RADIUS, spec.WHEEL_WIDTH)
            elements.append(
                _link(
                    name, spec.WHEEL_MASS, inertia, cylinder, rpy=_xyz((1.5707963267948966, 0, 0))
                )
            )
            xyz = (fx * spec.WHEELBASE / 2, fy * spec.TRACK / 2, 0.0)
            elements.append(_fixed_joint(f"{name}_joint", spec.BASE_LINK, name, xyz))
    return elements


def _mujoco_compiler() -> ET.Element:
    # MuJoCo reads this extension tag; other URDF consumers ignore it.
    mujoco = ET.Element("mujoco")
    ET.SubElement(
        mujoco,
        "compiler",
        fusestatic="false",
        discardvisual="true",
        strippath="false",
        balanceinertia="true",
    )
    return mujoco


@functools.cache
def composed_urdf() -> str:
    """The Husky + Panda URDF as a string (mesh paths absolute)."""
    robot = ET.Element("robot", name="husky_panda")
    robot.append(_mujoco_compiler())
    robot.extend(_husky_elements())
    panda = panda_urdf_tree().getroot()
    robot.extend(list(panda))
    robot.append(
        _fixed_joint("arm_mount_joint", spec.BASE_LINK, spec.ARM_ROOT_LINK, spec.ARM_MOUNT_XYZ)
    )
    ET.indent(robot)
    return ET.tostring(robot, encoding="unicode")


def export_urdf(path: str | Path) -> Path:
    """Write the composed URDF to ``path`` and return it."""
    path = Path(path)
    path.write_text(composed_urdf())
    return path
