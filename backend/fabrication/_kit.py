"""``build_kit``: from a design to a print-ready, assembly-ready robot kit, in memory.

Stages (the names ``progress`` reports, with the share done):

1. ``compile``: the compiler's parts and skeleton; a design the compiler finds invalid
   is rejected (``invalid_design``).
2. ``fit``: a servo per joint and the fit check (:mod:`backend.fabrication._mount`);
   any failure rejects the design and the later stages are skipped.
3. ``mesh``: print lattices (``pitch_m``), knuckles split (:mod:`._solid`).
4. ``sweep``: joint limits by sweep, joints in appendage-major order, proximal first
   (:mod:`._sweep`); a joint that cannot turn a single step either way is rejected
   (``joint_locked``).
5. ``carve``: marching cubes and manifold3d booleans (:mod:`._carve`); a part split into
   pieces by its cavities is rejected (``part_split``).
6. ``export``: masses (:mod:`._mass`), STL (millimetres), URDF, MJCF, BOM, ``kit.json``
   and the assembly README, all as bytes; ``Kit.to_zip_bytes()`` is deterministic.
"""

from __future__ import annotations

import io
import json
import time
import zipfile
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

import numpy as np

from backend.compiler import CompiledDesign, compile_design
from backend.design import Design
from backend.fabrication._bom import Bom, bill_of_materials
from backend.fabrication._carve import (
    carve,
    child_tools,
    field_to_manifold,
    manifold_to_trimesh,
    parent_tools,
)
from backend.fabrication._hardware import (
    MM,
    PLA_DENSITY_KG_M3,
    PLA_INFILL,
    PLA_SHELL_M,
    Box,
)
from backend.fabrication._mass import (
    MassProperties,
    child_hardware_mass,
    combine,
    mesh_mass,
    parent_hardware_mass,
)
from backend.fabrication._mjcf import mjcf_xml
from backend.fabrication._mount import FabReason, FitConfig, JointMount, plan_mounts
from backend.fabrication._solid import build_fields, part_field
from backend.fabrication._sweep import JointSweep, SweepConfig, rotation, sweep_joint
from backend.fabrication._urdf import JointSpec, LinkSpec, urdf_xml

KIT_FORMAT = "morpho.kit/1"
_ZIP_DATE = (2026, 1, 1, 0, 0, 0)
"""Fixed timestamp of every zip entry (deterministic archives)."""

Progress = Callable[[str, float], None]


@dataclass(frozen=True)
class KitConfig:
    """Everything that shapes a kit; saved resolved into ``kit.json``."""

    pitch_m: float = 1.5 * MM
    """Print lattice pitch of the organic surfaces. Measured (``docs/fabrication.md``): 1 mm
    costs about 8x the time of 1.5 mm for sub-millimetre surface changes; the hardware
    cavities, holes and channels are exact booleans whatever the pitch."""
    compile_resolution: int = 64
    """Grid of the compiler's validity check (the sampler's filter uses 64 as well)."""
    fit: FitConfig = field(default_factory=FitConfig)
    sweep: SweepConfig = field(default_factory=SweepConfig)
    validate_mujoco: bool = True
    """Load the URDF and MJCF in MuJoCo before returning (a kit that does not load is a bug)."""

    def to_dict(self) -> dict:
        return asdict(self)


PRESETS: dict[str, KitConfig] = {
    "print": KitConfig(),
    "preview": KitConfig(pitch_m=2.5 * MM, sweep=SweepConfig(step_rad=float(np.deg2rad(10.0)))),
}
"""Named configs: ``print`` (the kit to download) and ``preview`` (coarse, for the studio)."""


@dataclass
class PartResult:
    """One printed part."""

    name: str
    uncarved: object
    """``trimesh.Trimesh`` of the designed solid (before split, sweep and cavities), metres."""
    carved: object
    """``trimesh.Trimesh`` of the part as printed, metres, world frame."""
    volume_m3: float
    pla_g: float
    link_mass: MassProperties
    """The link: printed part plus the hardware fixed to it."""

    def to_dict(self) -> dict:
        return {
            "name": self.name,
            "stl": f"parts/{self.name}.stl",
            "volume_cm3": round(self.volume_m3 * 1e6, 3),
            "area_cm2": round(float(self.carved.area) * 1e4, 2) if len(self.carved.faces) else 0.0,
            "pla_g": round(self.pla_g, 2),
            "link_mass_kg": round(self.link_mass.mass_kg, 6),
            "link_com_m": np.round(self.link_mass.com_m, 6).tolist(),
            "link_inertia_kg_m2": self.link_mass.inertia_kg_m2.tolist(),
            "watertight": bool(self.carved.is_watertight),
        }


@dataclass
class Kit:
    """A built (or rejected) kit, in memory."""

    design: Design
    config: KitConfig
    compiled: CompiledDesign
    mounts: list[JointMount]
    reasons: list[FabReason]
    parts: dict[str, PartResult] = field(default_factory=dict)
    sweeps: dict[str, JointSweep] = field(default_factory=dict)
    bom: Bom | None = None
    files: dict[str, bytes] = field(default_factory=dict)
    """Kit files by path inside the kit (``parts/root.stl``, ``robot.urdf``, …)."""
    timings_s: dict[str, float] = field(default_factory=dict)
    """Seconds per stage (compile, fit, mesh, sweep, carve, export)."""

    @property
    def rejected(self) -> bool:
        return bool(self.reasons)

    def hardware(self) -> list[tuple[str, Box]]:
        """Every hardware box as (joint name, box) with its world pose: servo, frame plate,
        H101 plates, and the insert blocks the fit check measures (``*_inserts``)."""
        out = []
        for m in self.mounts:
            out += [(m.name, b) for b in (m.servo(), *m.frame(), *m.h101(), m.h101_inserts())]
        return out

    def joint_transform(self, joint: str, angle_rad: float) -> np.ndarray:
        """(4, 4) world transform that turns joint ``joint``'s child (and its hinge frame)
        by ``angle_rad`` from the rest pose about the hinge: for animating sweeps."""
        m = next((x for x in self.mounts if x.name == joint), None)
        if m is None:
            raise KeyError(f"no joint {joint!r}; joints are {[x.name for x in self.mounts]}")
        R = rotation(m.axis, angle_rad)
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = R, m.joint_m - R @ m.joint_m
        return T

    def to_zip_bytes(self) -> bytes:
        """The kit as a zip archive (sorted names, fixed timestamps: same kit, same bytes)."""
        buf = io.BytesIO()
        with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED) as zf:
            for name in sorted(self.files):
                info = zipfile.ZipInfo(name, date_time=_ZIP_DATE)
                info.compress_type = zipfile.ZIP_DEFLATED
                info.external_attr = 0o644 << 16
                zf.writestr(info, self.files[name])
        return buf.getvalue()


def _report(progress: Progress | None, stage: str, frac: float) -> None:
    if progress is not None:
        progress(stage, float(min(max(frac, 0.0), 1.0)))


def _robot_name(design: Design) -> str:
    return "morpho_" + "_".join(str(n) for n in design.topology)


def build_kit(
    design: Design,
    *,
    config: KitConfig | None = None,
    progress: Progress | None = None,
) -> Kit:
    """Build the kit of ``design`` (module docstring). Never raises for a design that is
    well-formed; an unbuildable one comes back with ``kit.rejected`` and ``kit.reasons``."""
    cfg = config or PRESETS["print"]
    times: dict[str, float] = {}
    t = time.perf_counter()
    _report(progress, "compile", 0.0)
    compiled = compile_design(design, resolution=cfg.compile_resolution)
    times["compile"] = time.perf_counter() - t
    if not compiled.valid:
        reasons = [FabReason("invalid_design", f"{r.code}: {r.message}") for r in compiled.reasons]
        kit = Kit(design, cfg, compiled, [], reasons, timings_s=times)
        kit.files = {"kit.json": _kit_json(kit)}
        return kit

    t = time.perf_counter()
    _report(progress, "fit", 0.0)
    mounts = plan_mounts(compiled, config=cfg.fit)
    reasons = [r for m in mounts for r in m.reasons]
    times["fit"] = time.perf_counter() - t
    kit = Kit(design, cfg, compiled, mounts, reasons, timings_s=times)
    if reasons:
        kit.files = {"kit.json": _kit_json(kit)}
        return kit

    t = time.perf_counter()
    _report(progress, "mesh", 0.0)
    fields = build_fields(compiled, pitch_m=cfg.pitch_m)
    uncarved = {}
    for i, p in enumerate(compiled.parts):
        uncarved[p.name] = manifold_to_trimesh(field_to_manifold(part_field(p, cfg.pitch_m)))
        _report(progress, "mesh", (i + 1) / len(compiled.parts))
    times["mesh"] = time.perf_counter() - t

    t = time.perf_counter()
    for i, m in enumerate(mounts):
        _report(progress, "sweep", i / len(mounts))
        sw = sweep_joint(fields[m.parent], fields[m.child], m, config=cfg.sweep)
        kit.sweeps[m.name] = sw
        if sw.upper_rad - sw.lower_rad <= 0.0:
            reasons.append(
                FabReason("joint_locked", f"joint {m.name} cannot turn one step either way", m.name)
            )
    for pf in fields.values():
        pf.drop_crumbs(cfg.sweep.min_piece_share)
    times["sweep"] = time.perf_counter() - t
    _report(progress, "sweep", 1.0)

    t = time.perf_counter()
    tools: dict[str, list] = {name: [] for name in fields}
    for m in mounts:
        cable_to = (
            np.zeros(3) if m.parent == "root" else next(x.joint_m for x in mounts if x.name == m.parent)
        )
        tools[m.parent] += parent_tools(m, cable_to)
        tools[m.child] += child_tools(m)
    carved = {}
    for i, (name, pf) in enumerate(fields.items()):
        body = field_to_manifold(pf)
        man, pieces, _ = carve(body, tools[name])
        if pieces != 1:
            reasons.append(
                FabReason(
                    "part_split",
                    f"part {name} comes out in {pieces} pieces after carving"
                    if pieces
                    else f"part {name} is carved away entirely",
                    name if name != "root" else "",
                )
            )
        carved[name] = manifold_to_trimesh(man)
        _report(progress, "carve", (i + 1) / len(fields))
    times["carve"] = time.perf_counter() - t

    t = time.perf_counter()
    _report(progress, "export", 0.0)
    hw: dict[str, list[MassProperties]] = {name: [] for name in fields}
    for m in mounts:
        hw[m.parent] += parent_hardware_mass(m)
        hw[m.child] += child_hardware_mass(m)
    for name, mesh in carved.items():
        pla = mesh_mass(mesh) if len(mesh.faces) else MassProperties(0.0, np.zeros(3), np.zeros((3, 3)))
        kit.parts[name] = PartResult(
            name=name,
            uncarved=uncarved[name],
            carved=mesh,
            volume_m3=float(mesh.volume) if len(mesh.faces) else 0.0,
            pla_g=pla.mass_kg * 1000.0,
            link_mass=combine([pla, *hw[name]]),
        )
    n_radial = sum(m.family == "radial" for m in mounts)
    kit.bom = bill_of_materials(
        n_radial=n_radial, n_lateral=len(mounts) - n_radial, pla_g=sum(p.pla_g for p in kit.parts.values())
    )
    if not reasons:
        kit.files = _export_files(kit)
    else:
        kit.files = {"kit.json": _kit_json(kit)}
    times["export"] = time.perf_counter() - t
    _report(progress, "export", 1.0)
    return kit


def _link_specs(kit: Kit) -> tuple[list[LinkSpec], list[JointSpec]]:
    origin = {"root": np.zeros(3)} | {m.name: m.joint_m for m in kit.mounts}
    links = [LinkSpec(name, origin[name], p.link_mass, f"parts/{name}.stl") for name, p in kit.parts.items()]
    joints = [
        JointSpec(
            f"j_{m.name}",
            m.parent,
            m.child,
            m.axis,
            kit.sweeps[m.name].lower_rad,
            kit.sweeps[m.name].upper_rad,
        )
        for m in kit.mounts
    ]
    return links, joints


def _export_files(kit: Kit) -> dict[str, bytes]:
    files: dict[str, bytes] = {}
    for name, p in kit.parts.items():
        mm = p.carved.copy()
        mm.apply_scale(1000.0)
        files[f"parts/{name}.stl"] = mm.export(file_type="stl")
    links, joints = _link_specs(kit)
    robot = _robot_name(kit.design)
    files["robot.urdf"] = urdf_xml(robot, links, joints).encode()
    pieces = {ln.name: (4 + 2 * kit.design.n_appendages if ln.name == "root" else 4) for ln in links}
    files["robot.xml"] = mjcf_xml(
        robot,
        links,
        joints,
        {n: p.carved for n, p in kit.parts.items()},
        stl_files={f"{n}.stl": files[f"parts/{n}.stl"] for n in kit.parts},
        pieces_per_link=pieces,
    ).encode()
    assert kit.bom is not None
    files["bom.csv"] = kit.bom.to_csv().encode()
    files["bom.md"] = kit.bom.to_markdown().encode()
    files["design.json"] = kit.design.to_json().encode()
    files["kit.json"] = _kit_json(kit)
    files["README.md"] = _readme(kit).encode()
    if kit.config.validate_mujoco:
        _validate_in_mujoco(files)
    return files


def _validate_in_mujoco(files: dict[str, bytes]) -> None:
    """Both robot files load in MuJoCo from a directory laid out like the kit."""
    import tempfile
    from pathlib import Path

    import mujoco

    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        for name, data in files.items():
            (root / name).parent.mkdir(parents=True, exist_ok=True)
            (root / name).write_bytes(data)
        mujoco.MjModel.from_xml_path(str(root / "robot.urdf"))
        mujoco.MjModel.from_xml_path(str(root / "robot.xml"))


def _kit_json(kit: Kit) -> bytes:
    doc = {
        "format": KIT_FORMAT,
        "rejected": kit.rejected,
        "reasons": [r.to_dict() for r in kit.reasons],
        "config": kit.config.to_dict(),
        "units": {"stl": "mm", "urdf": "m", "mjcf": "m", "angles": "rad"},
        "pla_model": {
            "density_kg_m3": PLA_DENSITY_KG_M3,
            "infill": PLA_INFILL,
            "shell_m": PLA_SHELL_M,
            "printed_mass": "density * min(V, infill * V + (1 - infill) * area * shell)",
        },
        "topology": list(kit.design.topology),
        "joints": [
            {
                **m.to_dict(),
                "urdf_joint": f"j_{m.name}",
                **(
                    {
                        "lower_rad": round(kit.sweeps[m.name].lower_rad, 6),
                        "upper_rad": round(kit.sweeps[m.name].upper_rad, 6),
                        "stop_lower": kit.sweeps[m.name].stop_lower,
                        "stop_upper": kit.sweeps[m.name].stop_upper,
                    }
                    if m.name in kit.sweeps
                    else {}
                ),
            }
            for m in kit.mounts
        ],
        "parts": [p.to_dict() for p in kit.parts.values()],
        "bom": kit.bom.to_dict() if kit.bom else None,
    }
    return (json.dumps(doc, indent=2) + "\n").encode()


def _readme(kit: Kit) -> str:
    n = len(kit.mounts)
    radial = [m.name for m in kit.mounts if m.family == "radial"]
    lateral = [m.name for m in kit.mounts if m.family == "lateral"]
    pla = sum(p.pla_g for p in kit.parts.values())
    assert kit.bom is not None
    lines = [
        f"# Robot kit {_robot_name(kit.design)}",
        "",
        f"{len(kit.parts)} printed parts, {n} Dynamixel XL330-M288-T servos, "
        f"{pla:.0f} g of PLA, about ${round(kit.bom.total_usd)} (see `bom.md`).",
        "",
        "## Units and files",
        "",
        "- `parts/*.stl`: one file per printed part, in **millimetres**, in the assembled robot's "
        "frame (place each part on the bed as you like).",
        "- `robot.urdf` and `robot.xml` (MJCF) are in **metres** and radians; they load as they are "
        "in MuJoCo (`mujoco.MjModel.from_xml_path`) and in URDF tools.",
        "- `kit.json`: per joint its limits, mount type and servo pose; per part its volume, PLA "
        "grams and link mass.",
        "",
        "## Printing",
        "",
        f"PLA, 0.4 mm nozzle, 0.3 mm layers, {PLA_INFILL:.0%} infill (the PLA grams assume a slicer's "
        f"default profile: a {PLA_SHELL_M * 1000:.2f} mm solid shell plus {PLA_INFILL:.0%} infill). "
        "Every cavity has 0.3 mm of clearance; print the parts with supports for the cavities.",
        "",
        "## Assembly",
        "",
        "1. Press 12 M3 heat-set inserts per servo into the holes with a soldering iron at about "
        "220 °C: six behind each servo's frame (in the parent part), six behind each hinge frame "
        "(in the child part).",
        "2. Fit each servo's parent-side frame: "
        + "; ".join(
            f"{frame} for joints {', '.join(names)}"
            for frame, names in (
                ("FPX330-S102 base frame (radial)", radial),
                ("FPX330-S101 side frame (lateral)", lateral),
            )
            if names
        )
        + ".",
        "3. Seat each servo in its parent part's cavity (horn on the hinge) and screw the frame to "
        "the inserts.",
        "4. Fit the FPX330-H101 hinge frame to the horn and idler, set the servo to its centre "
        "position (the design's rest pose, angle 0), and screw the child part to the hinge frame.",
        "5. Chain the servos with the Cable-X3P cables through the cable channels toward the root, "
        "and connect the first servo of each appendage to the U2D2 power hub and U2D2.",
        "6. Set the joint limits from `kit.json` in each servo (min/max position limit) before "
        "the first move.",
        "",
    ]
    return "\n".join(lines)
