"""The elastic description of a robot: link materials and sections, actuator and joint stiffness.

Robot file keys (all optional until an analysis needs them)::

    [elastic]
    actuator_stiffness = [k1, k2, k3]   # per actuator q1..q3: N/m for a prismatic actuator,
                                        # N m/rad for a revolute one (the actuated joint's type)
    joint_stiffness = {phi2a = 500.0}   # optional, passive joints by name: N m/rad or N/m
    [elastic.materials.NAME]            # a material of this file: E, G (Pa), density (kg/m^3)
    E = 70e9
    G = 26e9
    density = 2700.0

    [bodies.bar1_a]                     # a link body
    material = "carbon-tube"            # bundled (robots/materials/materials.toml) or [elastic.materials]
    section = "tube"                    # rod / tube / box with its dimensions (m)
    radius = 0.0105
    inner_radius = 0.00275

A link body with a ``material`` and a section has a mass that follows from them (density x
section area x length): ``mass`` and ``linear_density`` may then be left out, and when one is
given it must agree within :data:`MASS_RTOL` (the tables give densities to two or three
digits), or the file is refused with a one-line error. Bodies that are not links (sliders, the
platform, the parallelogram's short sides) are rigid; a link without a material is refused by
the stiffness analysis (:meth:`ElasticDescription.link`), never silently taken as rigid.

The actuator stiffness is the drive's when the robot declares one (:func:`actuator_stiffness`:
the transmission's ``axial_stiffness``), else ``actuator_stiffness`` here.

Section constants (SI; ``a`` the link's body axis, ``b = (a+1) % 3``, ``c = (a+2) % 3``):

* rod of radius r: ``A = pi r^2``, ``I_b = I_c = pi r^4 / 4``, ``J = pi r^4 / 2``;
* tube (r, r_i): ``A = pi (r^2 - r_i^2)``, ``I = pi (r^4 - r_i^4) / 4``, ``J = 2 I``;
* box (width w along b, height h along c): ``A = w h``, ``I_b = w h^3 / 12``,
  ``I_c = h w^3 / 12``, ``J = s t^3 (1/3 - 0.21 (t/s) (1 - t^4 / (12 s^4)))`` with ``s, t`` the
  longer and shorter side (Roark's formula for a solid rectangle, within 4 %).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from workbench.bundled import folder as bundled_folder
from workbench.errors import InputError

#: relative tolerance between an explicit mass and density x section x length
MASS_RTOL = 5e-3
#: the bundled materials table (package data beside the robot files: workbench.bundled)
MATERIALS_FILE = bundled_folder("robots") / "materials" / "materials.toml"
_MATERIAL_KEYS = {"E", "G", "density", "source", "note"}
_ELASTIC_KEYS = {"actuator_stiffness", "joint_stiffness", "materials", "note"}


@dataclass(frozen=True)
class Material:
    """An isotropic material: ``E``, ``G`` (Pa), ``density`` (kg/m^3)."""

    name: str
    E: float
    G: float
    density: float
    source: str = ""


@dataclass(frozen=True)
class LinkElastic:
    """A link's beam: material, section constants and body axis.

    Attributes
    ----------
    material : Material
    axis : int
        The body-frame axis along the link.
    A : float
        Section area, m^2.
    I : ndarray, shape (3,)
        Second moments of area about the body axes (``I[axis]`` unused: the torsion constant
        is ``J``), m^4.
    J : float
        Torsion constant, m^4.
    """

    material: Material
    axis: int
    A: float
    I: np.ndarray
    J: float

    def tip_compliance(self, L: float, d: np.ndarray) -> np.ndarray:
        """The 6x6 compliance of the link as a cantilever of length ``L`` clamped at its base,
        at its tip, in body axes: ``[u; phi] = C [F; M]`` (Euler-Bernoulli, no shear
        deformation). ``d`` (3,) is the unit body-frame direction from the base to the tip
        (``+-e_axis``)."""
        E, G = self.material.E, self.material.G
        a = self.axis
        C = np.zeros((6, 6))
        dd = np.outer(d, d)
        C[:3, :3] += L / (E * self.A) * dd
        C[3:, 3:] += L / (G * self.J) * dd
        for k in ((a + 1) % 3, (a + 2) % 3):
            b1 = np.eye(3)[k]                       # displacement direction
            b2 = np.cross(d, b1)                    # bending moment axis for that displacement
            Ib = float(self.I[int(np.argmax(np.abs(b2)))])
            EI = E * Ib
            C[:3, :3] += L ** 3 / (3 * EI) * np.outer(b1, b1)
            C[3:, 3:] += L / EI * np.outer(b2, b2)
            # a moment about b2 moves the tip along b1 by M L^2 / (2 EI); a force along b1
            # turns it about b2 by F L^2 / (2 EI)
            C[:3, 3:] += L ** 2 / (2 * EI) * np.outer(b1, b2)
            C[3:, :3] += L ** 2 / (2 * EI) * np.outer(b2, b1)
        return C


@dataclass(frozen=True)
class ElasticDescription:
    """What a robot file says about its elasticity (:mod:`workbench.robots.elastic`).

    Attributes
    ----------
    links : dict of str to LinkElastic
        Link bodies with a material and a section.
    actuator_stiffness : ndarray, shape (3,), or None
        ``[elastic] actuator_stiffness`` (N/m or N m/rad).
    joint_stiffness : dict of str to float
        Passive joints with a stiffness (N m/rad or N/m), by joint name.
    unresolved : dict of str to str
        Link bodies without a material or section, and why (the analysis names them).
    """

    links: dict = field(default_factory=dict)
    actuator_stiffness: np.ndarray | None = None
    joint_stiffness: dict = field(default_factory=dict)
    unresolved: dict = field(default_factory=dict)

    def link(self, body: str, source: str = "robot") -> LinkElastic:
        """The beam of a link body, or a one-line error naming the key to add."""
        if body not in self.links:
            why = self.unresolved.get(body, "no material")
            raise InputError(f"the stiffness analysis needs a material and a section for the "
                             f"link {body} ({why}): add material = \"...\" and a section",
                             source, f"bodies.{body}")
        return self.links[body]


def bundled_materials() -> dict:
    """The bundled materials table (``robots/materials/materials.toml``): name -> :class:`Material`
    (a new dict each call; the file is parsed again only when it changed: every link body with
    a material asks, 140 times in a synthesis that scales a robot 20 times)."""
    import os

    st = os.stat(MATERIALS_FILE)
    return dict(_materials_table(str(MATERIALS_FILE), st.st_mtime_ns, st.st_size))


@functools.lru_cache(maxsize=4)
def _materials_table(path: str, mtime_ns: int, size: int) -> dict:
    """The materials file at ``path`` parsed (keyed on its modification time and size)."""
    import tomllib

    with open(path, "rb") as f:
        data = tomllib.load(f)
    return {k: Material(k, float(v["E"]), float(v["G"]), float(v["density"]), v.get("source", ""))
            for k, v in data["materials"].items()}


def section_constants(section: str, dims: Mapping, axis: int):
    """``(A, I (3,), J)`` of a section (see the module docstring), or None for ``slender``."""
    I = np.zeros(3)
    b, c = (axis + 1) % 3, (axis + 2) % 3
    if section == "rod":
        r = dims["radius"]
        A, Ib, J = math.pi * r * r, math.pi * r ** 4 / 4, math.pi * r ** 4 / 2
        I[b] = I[c] = Ib
    elif section == "tube":
        r, ri = dims["radius"], dims["inner_radius"]
        A, Ib = math.pi * (r * r - ri * ri), math.pi * (r ** 4 - ri ** 4) / 4
        I[b] = I[c] = Ib
        J = 2 * Ib
    elif section == "box":
        w, h = dims["width"], dims["height"]
        A = w * h
        I[b], I[c] = w * h ** 3 / 12, h * w ** 3 / 12
        s, t = max(w, h), min(w, h)
        J = s * t ** 3 * (1 / 3 - 0.21 * (t / s) * (1 - t ** 4 / (12 * s ** 4)))
    else:
        return None
    return A, I, J


def _materials(ck, data: Mapping) -> dict:
    mats = bundled_materials()
    el = data.get("elastic", {})
    own = el.get("materials", {}) if isinstance(el, Mapping) else {}
    if not isinstance(own, Mapping):
        ck.err("elastic.materials", "expected tables [elastic.materials.NAME] with E, G, density")
        return mats
    for name, t in own.items():
        path = f"elastic.materials.{name}"
        if not isinstance(t, Mapping):
            ck.err(path, "expected a table with E, G (Pa) and density (kg/m^3)")
            continue
        ck.unknown(t, _MATERIAL_KEYS, path)
        E = ck.number(t, "E", path, positive=True, unit="Pa")
        G = ck.number(t, "G", path, positive=True, unit="Pa")
        rho = ck.number(t, "density", path, nonneg=True, unit="kg/m^3")
        if None not in (E, G, rho):
            mats[name] = Material(name, E, G, rho, str(t.get("source", "")))
    return mats


def link_table(ck, t: Mapping, path: str, length: float, axis: int, data: Mapping) -> Mapping:
    """A link body's table with the mass that its material and section give (the hook of
    :func:`workbench.robots.description.parse_robot`): ``linear_density`` filled in when
    neither it nor ``mass`` is given; a one-line error when an explicit one disagrees by more
    than :data:`MASS_RTOL`. Returned without ``material`` (the description's body parser
    knows inertia only)."""
    if "material" not in t:
        return t
    out = {k: v for k, v in t.items() if k != "material"}
    name = t["material"]
    mats = _materials(ck, data)
    if not isinstance(name, str) or name not in mats:
        ck.err(f"{path}.material", f"expected one of {', '.join(sorted(mats))} (bundled or "
                                   f"[elastic.materials]), got {name!r}")
        return out
    sec = t.get("section")
    try:
        dims = {k: float(t[k]) for k in ("radius", "inner_radius", "width", "height") if k in t}
        got = section_constants(sec, dims, axis) if isinstance(sec, str) else None
    except (KeyError, TypeError, ValueError):
        got = None                                  # the body parser says what is missing
    if got is None:
        return out
    rho_l = mats[name].density * got[0]
    if "mass" not in t and "linear_density" not in t:
        out["linear_density"] = rho_l
        return out
    given = (t.get("linear_density") if "linear_density" in t
             else (t["mass"] / length if isinstance(t.get("mass"), (int, float)) and length > 0
                   else None))
    if isinstance(given, (int, float)) and not isinstance(given, bool) and \
            abs(given - rho_l) > MASS_RTOL * max(rho_l, 1e-300):
        ck.err(path, f"the explicit mass ({given * length:.6g} kg, {given:.6g} kg/m) differs "
                     f"from {name} density x section area x length ({rho_l * length:.6g} kg, "
                     f"{rho_l:.6g} kg/m) by {abs(given / rho_l - 1) * 100:.2g} % "
                     f"(tolerance {MASS_RTOL * 100:g} %): give one or make them agree")
    return out


def parse(ck, data: Mapping, links: Mapping, joint_names, n_actuators: int) -> ElasticDescription:
    """The ``[elastic]`` table and the links' materials and sections.

    Parameters
    ----------
    ck : the description's checker (collects one-line errors)
    data : the robot table
    links : dict
        Link body name -> (geometry key of its length, body axis).
    joint_names : iterable of str
        The passive joints (keys of ``joint_stiffness``).
    """
    el = data.get("elastic", {})
    if not isinstance(el, Mapping):
        ck.err("elastic", "expected a table")
        el = {}
    ck.unknown(el, _ELASTIC_KEYS, "elastic")
    mats = _materials(ck, data)
    k_act = None
    if "actuator_stiffness" in el:
        v = ck.vector(el, "actuator_stiffness", "elastic", n_actuators, "N/m or N m/rad")
        if v is not None:
            if np.any(v <= 0):
                ck.err("elastic.actuator_stiffness", f"expected positive stiffnesses, got {v.tolist()}")
            else:
                k_act = v
    joints = {}
    js = el.get("joint_stiffness", {})
    if not isinstance(js, Mapping):
        ck.err("elastic.joint_stiffness", "expected a table {joint = stiffness}")
        js = {}
    ck.unknown(js, set(joint_names), "elastic.joint_stiffness")
    for k in js:
        if k in joint_names:
            v = ck.number(js, k, "elastic.joint_stiffness", positive=True, unit="N m/rad or N/m")
            if v is not None:
                joints[k] = v
    bodies = data.get("bodies", {}) if isinstance(data.get("bodies"), Mapping) else {}
    out, unresolved = {}, {}
    for name, (_, axis) in links.items():
        t = bodies.get(name)
        if not isinstance(t, Mapping) or "material" not in t:
            unresolved[name] = "no material"
            continue
        if t["material"] not in mats:
            continue                                # link_table said so
        sec = t.get("section")
        try:
            dims = {k: float(t[k]) for k in ("radius", "inner_radius", "width", "height")
                    if k in t}
            got = section_constants(sec, dims, axis) if isinstance(sec, str) else None
        except (KeyError, TypeError, ValueError):
            got = None
        if got is None:
            unresolved[name] = f"section {sec!r} has no area"
            continue
        A, I, J = got
        out[name] = LinkElastic(mats[t["material"]], axis, A, I, J)
    return ElasticDescription(out, k_act, joints, unresolved)


def actuator_stiffness(description, source: str = "robot") -> np.ndarray:
    """The axial (or torsional) stiffness of each actuator and its transmission, shape (3,).

    A drive declared for the actuator (``description.drives``, when the robot file names
    drives: each with a ``transmission`` whose ``axial_stiffness`` is N/m for a screw or belt,
    N m/rad at the output for a gear) gives it; otherwise ``[elastic] actuator_stiffness``.
    A one-line error names the key when neither is there.
    """
    el = getattr(description, "elastic", None)
    direct = None if el is None else el.actuator_stiffness
    drives = getattr(description, "drives", None) or {}
    out = []
    for k in range(len(description.legs)):
        key = f"q{k + 1}"
        drive = drives.get(key) if isinstance(drives, Mapping) else None
        tr = getattr(drive, "transmission", None)
        kd = getattr(tr, "axial_stiffness", None)
        if kd is not None:
            out.append(float(kd))
        elif direct is not None:
            out.append(float(direct[k]))
        else:
            raise InputError(f"no stiffness for actuator {key}: declare a drive or [elastic] "
                             "actuator_stiffness = [k1, k2, k3] (N/m, N m/rad)",
                             getattr(description, "source", source), "elastic.actuator_stiffness")
    return np.array(out)


__all__ = ["ElasticDescription", "LinkElastic", "MASS_RTOL", "Material", "actuator_stiffness",
           "bundled_materials", "link_table", "parse", "section_constants"]
