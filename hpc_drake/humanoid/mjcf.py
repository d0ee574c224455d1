"""What a Gymnasium MuJoCo model file says, read straight from the file (no Drake).

The files ship inside the gymnasium package (gymnasium/envs/mujoco/assets/: humanoid.xml of
Humanoid-v5, half_cheetah.xml of HalfCheetah-v5); `gymnasium_xml_path(name)` finds one at run
time. Drake's MJCF parser builds the multibody model from it (hpc_drake.humanoid.model,
hpc_drake.cheetah.model); this module reads the few numbers that parser does not use (joint
stiffness, motor gear, the MuJoCo body tree for parent-child collision filtering, contype /
conaffinity, settotalmass) and the geoms' sizes, from which the file's total mass follows
(`inertiafromgeom`: density x volume, scaled to `settotalmass` when the file sets it), as an
independent check of the parsed model.

Only what humanoid.xml and half_cheetah.xml use is supported: top-level <default> attributes
(no default classes), hinge, slide and free joints, <motor> actuators on joints, sphere and
capsule geoms (capsules by `fromto`, or by size and pos). Anything else raises ValueError
naming it, so a changed file is noticed rather than misread.
"""

from __future__ import annotations

import dataclasses
import importlib.resources
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

MJCF_DENSITY_DEFAULT = 1000.0  # kg/m^3, MuJoCo's default geom density


def gymnasium_xml_path(name: str) -> Path:
    """Gymnasium's own model file `name` (inside the installed gymnasium package)."""
    path = Path(str(importlib.resources.files("gymnasium") / "envs" / "mujoco" / "assets" / name))
    if not path.is_file():
        raise FileNotFoundError(f"Gymnasium's model {name} is not at {path}: is gymnasium (>= 1.0) installed?")
    return path


def humanoid_xml_path() -> Path:
    """Gymnasium's own humanoid.xml (inside the installed gymnasium package)."""
    return gymnasium_xml_path("humanoid.xml")


@dataclass(frozen=True)
class MjcfJoint:
    name: str
    body: str
    type: str
    pos: tuple[float, float, float]  # the anchor, in its body's frame
    axis: tuple[float, float, float]  # unit, in its body's frame
    stiffness: float
    springref: float
    damping: float
    armature: float


@dataclass(frozen=True)
class MjcfMotor:
    name: str
    joint: str
    gear: float
    ctrl_range: tuple[float, float]


@dataclass(frozen=True)
class MjcfGeom:
    name: str
    body: str  # "world" for the worldbody's geoms
    type: str
    mass: float  # density x volume x the file's settotalmass scale (0 for a plane)
    contype: int = 1  # MuJoCo's collision bitmasks: a pair collides if contype & the other's
    conaffinity: int = 1  # conaffinity is nonzero either way round
    density_set: bool = False  # the geom (or the default) sets density or mass itself


@dataclass(frozen=True)
class MjcfModel:
    path: Path
    body_parent: dict[str, str]  # body -> its parent body ("world" for the root)
    body_pose: dict[str, tuple[tuple[float, ...], tuple[float, ...]]]  # body -> (pos, quat wxyz) in its parent
    joints: tuple[MjcfJoint, ...]
    motors: tuple[MjcfMotor, ...]
    geoms: tuple[MjcfGeom, ...]
    timestep: float  # <option timestep>
    root_height: float  # the root body's pos z: where the model starts
    mass_scale: float = 1.0  # settotalmass / (density x volume summed): MuJoCo's uniform rescale

    @property
    def bodies(self) -> tuple[str, ...]:
        return tuple(self.body_parent)

    @property
    def total_mass(self) -> float:
        return sum(g.mass for g in self.geoms)

    def geoms_of(self, body: str) -> list[str]:
        return [g.name for g in self.geoms if g.body == body]

    def joints_of(self, body: str) -> list[MjcfJoint]:
        return [j for j in self.joints if j.body == body]

    def geoms_collide(self, a: MjcfGeom, b: MjcfGeom) -> bool:
        """MuJoCo's rule for two geoms: different bodies, not parent and child (filterparent),
        and compatible bitmasks (contype of one & conaffinity of the other)."""
        if a.body == b.body:
            return False
        if self.body_parent.get(a.body) == b.body != "world" or self.body_parent.get(b.body) == a.body != "world":
            return False
        return bool(a.contype & b.conaffinity or b.contype & a.conaffinity)


HumanoidMjcf = MjcfModel  # the humanoid's name for it (hpc_drake.humanoid.model)


def _floats(text: str | None, n: int | None = None) -> list[float]:
    values = [float(v) for v in (text or "").split()]
    if n is not None and len(values) != n:
        raise ValueError(f"expected {n} numbers, got {text!r}")
    return values


def _attrs(element: ET.Element, defaults: dict[str, dict[str, str]]) -> dict[str, str]:
    if "class" in element.attrib or "childclass" in element.attrib:
        raise ValueError(f"MJCF default classes are not supported (element {element.tag} {element.attrib})")
    return {**defaults.get(element.tag, {}), **element.attrib}


def _geom_volume(attrs: dict[str, str], where: str) -> float:
    kind = attrs.get("type", "sphere")
    size = _floats(attrs.get("size"))
    if kind == "plane":
        return 0.0
    if kind == "sphere":
        return 4.0 / 3.0 * math.pi * size[0] ** 3
    if kind == "capsule":
        radius = size[0]
        if "fromto" in attrs:
            ends = _floats(attrs["fromto"], 6)
            length = math.dist(ends[:3], ends[3:])
        else:
            length = 2.0 * size[1]  # MuJoCo's size[1] is the half-length
        return math.pi * radius**2 * length + 4.0 / 3.0 * math.pi * radius**3
    raise ValueError(f"{where}: geom type {kind!r} is not supported")


def read_humanoid_mjcf(path: Path | str | None = None) -> MjcfModel:
    """Parse the humanoid's MJCF file (default: Gymnasium's own) into the numbers above."""
    return read_mjcf(path if path is not None else humanoid_xml_path())


def read_mjcf(path: Path | str) -> MjcfModel:
    """Parse a Gymnasium MJCF model file into the numbers above."""
    path = Path(path)
    root = ET.parse(path).getroot()
    defaults: dict[str, dict[str, str]] = {}
    for default in root.findall("default"):
        for child in default:
            if child.tag == "default":
                raise ValueError(f"{path}: nested <default> classes are not supported")
            defaults[child.tag] = dict(child.attrib)
    compiler = root.find("compiler")
    # (only joint ranges and geom orientations are angles, and Drake's parser reads those)
    if compiler is None or compiler.get("angle", "degree") not in ("degree", "radian"):
        raise ValueError(f"{path}: expected <compiler angle=\"degree\"> or \"radian\"")
    if compiler.get("inertiafromgeom") not in ("true", None):
        raise ValueError(f"{path}: expected inertia from geoms (inertiafromgeom)")
    option = root.find("option")
    timestep = float(option.get("timestep", 0.002)) if option is not None else 0.002

    body_parent: dict[str, str] = {}
    body_pose: dict[str, tuple[tuple[float, ...], tuple[float, ...]]] = {}
    joints: list[MjcfJoint] = []
    geoms: list[MjcfGeom] = []

    def visit(body: ET.Element, name: str) -> None:
        for i, geom in enumerate(body.findall("geom")):
            attrs = _attrs(geom, defaults)
            gname = attrs.get("name", f"{name}_geom{i}")
            density = float(attrs.get("density", MJCF_DENSITY_DEFAULT))
            mass = float(attrs["mass"]) if "mass" in attrs else density * _geom_volume(attrs, f"{path}: {gname}")
            geoms.append(MjcfGeom(gname, name, attrs.get("type", "sphere"), 0.0 if name == "world" else mass,
                                  int(attrs.get("contype", 1)), int(attrs.get("conaffinity", 1)),
                                  "density" in attrs or "mass" in attrs))
        for joint in body.findall("joint"):
            attrs = _attrs(joint, defaults)
            kind = attrs.get("type", "hinge")
            if kind not in ("hinge", "slide", "free"):
                raise ValueError(f"{path}: joint {attrs.get('name')!r} of type {kind!r} is not supported")
            axis = _floats(attrs.get("axis", "0 0 1"), 3)
            norm = math.sqrt(sum(a * a for a in axis))
            joints.append(MjcfJoint(attrs["name"], name, kind, tuple(_floats(attrs.get("pos", "0 0 0"), 3)),
                                    tuple(a / norm for a in axis), float(attrs.get("stiffness", 0.0)),
                                    float(attrs.get("springref", 0.0)), float(attrs.get("damping", 0.0)),
                                    float(attrs.get("armature", 0.0))))
        for child in body.findall("body"):
            child_name = child.attrib["name"]
            body_parent[child_name] = name
            unsupported = {"euler", "axisangle", "xyaxes", "zaxis"} & set(child.attrib)
            if unsupported:
                raise ValueError(f"{path}: body {child_name!r} orientation by {sorted(unsupported)} is not supported")
            body_pose[child_name] = (tuple(_floats(child.get("pos", "0 0 0"), 3)),
                                     tuple(_floats(child.get("quat", "1 0 0 0"), 4)))
            visit(child, child_name)

    worldbody = root.find("worldbody")
    visit(worldbody, "world")
    roots = worldbody.findall("body")
    if len(roots) != 1:
        raise ValueError(f"{path}: expected one root body, found {len(roots)}")
    root_height = _floats(roots[0].get("pos", "0 0 0"), 3)[2]

    motors = []
    actuator = root.find("actuator")
    for element in list(actuator) if actuator is not None else []:
        if element.tag != "motor":
            raise ValueError(f"{path}: actuator <{element.tag}> is not supported (only <motor>)")
        attrs = _attrs(element, defaults)
        low, high = _floats(attrs.get("ctrlrange", "-inf inf"), 2)
        if attrs.get("ctrllimited", "true") != "true":
            low, high = -math.inf, math.inf
        gear = _floats(attrs.get("gear", "1"))[0]
        motors.append(MjcfMotor(attrs.get("name", attrs["joint"]), attrs["joint"], gear, (low, high)))
    mass_scale = 1.0
    if compiler.get("settotalmass") is not None:  # MuJoCo scales every body's mass and inertia
        mass_scale = float(compiler.get("settotalmass")) / sum(g.mass for g in geoms)
        geoms = [dataclasses.replace(g, mass=g.mass * mass_scale) for g in geoms]
    return MjcfModel(path, body_parent, body_pose, tuple(joints), tuple(motors), tuple(geoms), timestep,
                     root_height, mass_scale)
