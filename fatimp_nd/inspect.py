"""``fatimp inspect URDF_OR_NAME``: what a robot offers the framework, before a config uses it.

Prints the DOF (nq, nv), the joint tree with types and limits (position [rad | m],
velocity [rad/s | m/s], effort [N m | N]), the link masses [kg], the frames, and
the frames that are sensible end effectors for ``[task] frame``. ``yourdfpy``
parses and validates the URDF (joint tree, masses); Pinocchio builds the model
the simulator will use, so an unsupported joint type fails here as it would in a run.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from .exceptions import RobotError


def _load_urdf_tree(path: Path):
    """The URDF through yourdfpy (no meshes loaded); RobotError with the reason if it fails."""
    import yourdfpy

    try:
        urdf = yourdfpy.URDF.load(str(path), build_scene_graph=False, load_meshes=False,
                                  build_collision_scene_graph=False,
                                  load_collision_meshes=False)
    except Exception as e:  # yourdfpy raises many kinds (lxml, ValueError, KeyError...)
        msg = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise RobotError(f"{path}: yourdfpy cannot parse the URDF ({msg})") from e
    return urdf


def describe(urdf_or_name: str) -> str:
    """The inspection report of a URDF path or an example-robot-data robot name."""
    from .robot import RobotModel

    robot = RobotModel.resolve(urdf_or_name)
    path = robot.urdf_path
    urdf = _load_urdf_tree(path) if path is not None else None
    lines = [f"robot: {robot.source}", f"urdf: {path}"]
    if robot.srdf_path is not None:
        postures = ", ".join(robot.reference_postures()) or "none"
        lines.append(f"srdf: {robot.srdf_path} (reference postures: {postures})")
    g = ", ".join(f"{x:g}" for x in robot.model.gravity.linear)
    lines.append(f"DOF: nq = {robot.nq}, nv = {robot.nv}; total mass {robot.total_mass():.3f} kg; "
                 f"gravity [{g}] m/s^2")
    if urdf is not None and not urdf.validate():
        lines.append("yourdfpy validation: " + "; ".join(str(e) for e in urdf.errors))
    # joint tree -----------------------------------------------------------------
    lines.append("")
    lines.append("joint tree (parent link -> child link), limits: position, velocity, effort")
    if urdf is not None:
        children: dict[str, list] = {}
        for j in urdf.robot.joints:
            children.setdefault(j.parent, []).append(j)
        pin_joints = {j.name: j for j in robot.joints()}

        def walk(link: str, depth: int) -> None:
            for j in children.get(link, []):
                pad = "  " * depth
                desc = f"{pad}{j.name} [{j.type}] {j.parent} -> {j.child}"
                if j.type != "fixed":
                    info = pin_joints.get(j.name)
                    if info is not None:
                        unit = "m" if j.type == "prismatic" else "rad"
                        desc += (f"  q in [{info.lower:.4g}, {info.upper:.4g}] {unit}, "
                                 f"|v| <= {info.velocity:.4g}, |tau| <= {info.effort:.4g}")
                    if j.mimic is not None:
                        desc += f"  (mimics {j.mimic.joint}: Pinocchio treats it as independent)"
                lines.append(desc)
                walk(j.child, depth + 1)

        child_links = {j.child for j in urdf.robot.joints}
        roots = [lk.name for lk in urdf.robot.links if lk.name not in child_links]
        for root in roots:
            lines.append(f"{root} (base)")
            walk(root, 1)
        # link masses --------------------------------------------------------------
        lines.append("")
        lines.append("link masses [kg]")
        for link in urdf.robot.links:
            mass = link.inertial.mass if link.inertial is not None else None
            lines.append(f"  {link.name}: {mass:.4g}" if mass is not None
                         else f"  {link.name}: (no inertial)")
    # frames ---------------------------------------------------------------------
    lines.append("")
    names = robot.frame_names()
    lines.append(f"frames ({len(names)}): " + ", ".join(names))
    lines.append("end-effector candidates (for [task] frame): "
                 + (", ".join(robot.ee_candidates()) or "none"))
    return "\n".join(lines)


def _cmd_inspect(args: argparse.Namespace) -> int:
    print(describe(args.robot))
    return 0


def register(sub) -> None:
    """Add ``fatimp inspect`` to the CLI's subparsers."""
    p = sub.add_parser("inspect", help="print a robot's DOF, joint tree, limits, masses and "
                       "frames (a URDF path or an example-robot-data name)")
    p.add_argument("robot", help="a URDF file, or a robot name such as panda, ur5, kinova")
    p.set_defaults(func=_cmd_inspect)

