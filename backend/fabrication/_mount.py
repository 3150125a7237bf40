"""Servo placement per joint, the radial/lateral choice, and the fit check.

Placement (no freedom left): the horn axis lies on the hinge axis with the horn centre at
the joint, and the servo body points back into the parent along the parent's long axis
(servo +y = the parent's +x; the root's "long axis" at joint 0 is the spoke direction).
The hinge axis is always perpendicular to the parent's long axis (it is the parent's
width or depth axis), so this is a proper frame.

Mount choice: the parent-side frame is screwed to the parent through six inserts, so it
goes where the parent has material to take them. For each candidate (radial: S102 under
the bottom face, backed along the parent's axis; lateral: S101 on the +x or −x side face,
backed across the parent), the *backing* is the share of its insert block (the 7.5 mm of
material behind the plate) that lies inside the parent's solid. The mount with the most
backing wins (radial on ties, it is the stiffer one).

Fit criterion (all must hold; each failure names the joint, e.g. ``a1_s2``):

1. ``servo_not_enclosed``: at least ``min_enclosed`` of the servo box + a 2 mm wall
   (:func:`~backend.fabrication._hardware.servo_pocket`) lies inside the parent's solid,
   so the servo sits in a pocket that holds it (the rest may stand open, as on the paper's
   robots; the top 10 mm are always beyond the joint, in the child's end, so at most about
   70 % can be; a parent just as thick as the servo, with no walls, gives about 45 %).
2. ``frame_not_backed``: the chosen frame's insert block is at least ``min_backing``
   inside the parent (the inserts need material to melt into).
3. ``hinge_frame_not_backed``: the H101's insert block is at least ``min_backing``
   inside the child (the child is screwed to the hinge frame).
4. ``hardware_clash``: in a segment that is both a child and a parent, the hardware of its
   two joints (the H101 plates of its own joint, and the next joint's servo with its
   frame plate) may not overlap by more than ``max_clash`` of the smaller one's volume:
   solid parts cannot share space, so a segment too short for two servos (about 37-40 mm
   joint to joint) cannot be built. Insert blocks may overlap (the inserts are staggered).

Thresholds were set by measurement over 200 sampled valid designs (``docs/fabrication.md``):
the servo is 20 × 34 × 26 mm and sections are 1-4 cm. A quarter of the servo box + wall
in the parent is a servo sunk about half its depth into a pocket, screwed down by its
frame; a third of an insert block in material is two of its three insert rows. Stricter
values reject almost every sampled design, laxer ones would pass servos that hang in air.

Shares are measured on a 1 mm lattice of points inside each box against the parts as they
will be printed before carving: the compiler's SDFs with the knuckle splits applied
(:func:`~backend.fabrication._solid.split_sdf`), so a short parent's proximal cap, which
belongs to the grandparent's knuckle, does not count as backing.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from backend.compiler import CompiledDesign, Part
from backend.fabrication._hardware import (
    Box,
    frame_boxes,
    h101_boxes,
    h101_insert_block,
    servo_box,
    servo_pocket,
)
from backend.fabrication._solid import KnuckleCut, knuckle_cuts, split_sdf

MOUNTS = ("radial", "lateral+x", "lateral-x")
"""Candidate parent-side mounts, in tie-break order."""


@dataclass(frozen=True)
class FitConfig:
    """Thresholds of the fit check (see the module docstring)."""

    min_enclosed: float = 0.25
    """Share of the servo box + 2 mm wall that must lie inside the parent's solid."""
    min_backing: float = 0.3
    """Share of an insert block that must lie inside the part it is screwed to."""
    max_clash: float = 0.05
    """Largest overlap of two joints' hardware in one segment, as a share of the smaller."""
    sample_pitch_m: float = 0.001
    """Lattice pitch of the points that measure the shares."""


@dataclass(frozen=True)
class FabReason:
    """Why a design cannot be built (or a part could not be made)."""

    code: str
    message: str
    joint: str = ""
    """The joint's name (its child segment, ``a1_s2``), or empty."""

    def to_dict(self) -> dict:
        return {"code": self.code, "message": self.message, "joint": self.joint}


@dataclass
class JointMount:
    """One joint's servo, frames and fit measurements."""

    name: str
    """Joint name = its child segment's name (``a{appendage}_s{segment}``)."""
    parent: str
    child: str
    joint_m: np.ndarray
    """(3,) joint position, world frame."""
    axis: np.ndarray
    """(3,) unit hinge axis, world frame (positive rotation lifts the child by the right-hand rule)."""
    T_world_servo: np.ndarray
    """(4, 4) servo frame (see :mod:`backend.fabrication._hardware`)."""
    mount: str
    """``radial``, ``lateral+x`` or ``lateral-x``."""
    enclosed: float
    """Share of the servo box + 2 mm wall inside the parent."""
    backing: dict[str, float]
    """Backing share of every candidate mount."""
    hinge_backing: float
    """Share of the H101 insert block inside the child."""
    reasons: list[FabReason] = field(default_factory=list)

    @property
    def family(self) -> str:
        """``radial`` or ``lateral`` (the BOM's frame)."""
        return "radial" if self.mount == "radial" else "lateral"

    @property
    def fits(self) -> bool:
        return not self.reasons

    def servo(self) -> Box:
        return servo_box(self.T_world_servo)

    def frame(self) -> tuple[Box, Box]:
        """(frame plate, its insert block) in the parent."""
        return frame_boxes(self.T_world_servo, self.mount)

    def h101(self) -> list[Box]:
        return h101_boxes(self.T_world_servo)

    def h101_inserts(self) -> Box:
        return h101_insert_block(self.T_world_servo)

    def parent_hardware(self) -> list[Box]:
        """Everything fixed to the parent: servo body and frame plate."""
        return [self.servo(), self.frame()[0]]

    def to_dict(self) -> dict:
        return {
            "name": self.name,
            "parent": self.parent,
            "child": self.child,
            "joint_m": np.round(self.joint_m, 6).tolist(),
            "axis": np.round(self.axis, 6).tolist(),
            "T_world_servo": np.round(self.T_world_servo, 6).tolist(),
            "mount": self.mount,
            "frame": "FPX330-S102" if self.mount == "radial" else "FPX330-S101",
            "enclosed": round(self.enclosed, 4),
            "backing": {k: round(v, 4) for k, v in self.backing.items()},
            "hinge_backing": round(self.hinge_backing, 4),
            "fits": self.fits,
            "reasons": [r.to_dict() for r in self.reasons],
        }


def _inside_share(part: Part, cuts: list[KnuckleCut], box: Box, pitch_m: float) -> float:
    """Share of a box's volume inside the split ``part``."""
    pts = box.sample_points(pitch_m)
    return float(np.mean(split_sdf(part, cuts, pts) < 0.0))


def _overlap_share(a: list[Box], b: list[Box], pitch_m: float) -> float:
    """Overlap volume of two box sets over the smaller set's volume (sampled)."""
    pa = np.concatenate([x.sample_points(pitch_m) for x in a])
    in_b = np.min(np.stack([x.sdf(pa) for x in b]), axis=0) < 0.0
    va, vb = sum(x.volume_m3 for x in a), sum(x.volume_m3 for x in b)
    return float(in_b.mean()) * va / min(va, vb)


def servo_frame(joint_m: np.ndarray, axis: np.ndarray, parent_x: np.ndarray) -> np.ndarray:
    """(4, 4) ``T_world_servo``: z = hinge axis, y = parent's long axis, horn at the joint."""
    z = axis / np.linalg.norm(axis)
    y = parent_x - (parent_x @ z) * z
    y /= np.linalg.norm(y)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = np.cross(y, z), y, z, joint_m
    return T


def plan_mounts(compiled: CompiledDesign, *, config: FitConfig | None = None) -> list[JointMount]:
    """Place a servo at every joint (appendage-major order) and run the fit check."""
    cfg = config or FitConfig()
    skel = compiled.skeleton
    by_name = {p.name: p for p in compiled.parts}
    cuts = knuckle_cuts(compiled)
    mounts: list[JointMount] = []
    for n, sf in enumerate(skel.segments):
        if sf.index == 0:
            parent_name = "root"
            parent_x = skel.spokes[skel.appendage_spokes[sf.appendage]].R_world_base[:, 0]
        else:
            parent_name = f"a{sf.appendage}_s{sf.index - 1}"
            parent_x = skel.segments[n - 1].T_world_segment[:3, 0]
        name = f"a{sf.appendage}_s{sf.index}"
        parent, child = by_name[parent_name], by_name[name]
        T = servo_frame(sf.joint_m, sf.hinge_axis_world, parent_x)
        enclosed = _inside_share(parent, cuts, servo_pocket(T), cfg.sample_pitch_m)
        backing = {m: _inside_share(parent, cuts, frame_boxes(T, m)[1], cfg.sample_pitch_m) for m in MOUNTS}
        # Max over the candidates in tie-break order (radial first).
        mount = max(MOUNTS, key=lambda m: (backing[m], -MOUNTS.index(m)))
        hinge = _inside_share(child, cuts, h101_insert_block(T), cfg.sample_pitch_m)
        jm = JointMount(
            name=name,
            parent=parent_name,
            child=name,
            joint_m=sf.joint_m.copy(),
            axis=sf.hinge_axis_world / np.linalg.norm(sf.hinge_axis_world),
            T_world_servo=T,
            mount=mount,
            enclosed=enclosed,
            backing=backing,
            hinge_backing=hinge,
        )
        if enclosed < cfg.min_enclosed:
            jm.reasons.append(
                FabReason(
                    "servo_not_enclosed",
                    f"joint {name}: only {enclosed:.0%} of the servo and its 2 mm wall lie inside "
                    f"{parent_name} (needs {cfg.min_enclosed:.0%})",
                    name,
                )
            )
        if backing[mount] < cfg.min_backing:
            jm.reasons.append(
                FabReason(
                    "frame_not_backed",
                    f"joint {name}: {parent_name} backs at best {backing[mount]:.0%} of the frame's "
                    f"inserts ({mount}; needs {cfg.min_backing:.0%})",
                    name,
                )
            )
        if hinge < cfg.min_backing:
            jm.reasons.append(
                FabReason(
                    "hinge_frame_not_backed",
                    f"joint {name}: {name} backs only {hinge:.0%} of the hinge frame's inserts "
                    f"(needs {cfg.min_backing:.0%})",
                    name,
                )
            )
        mounts.append(jm)
    by_joint = {m.name: m for m in mounts}
    for m in mounts:
        a, k = m.name[1:].split("_s")
        nxt = by_joint.get(f"a{a}_s{int(k) + 1}")
        if nxt is None:
            continue
        mine = m.h101()
        theirs = [nxt.servo(), nxt.frame()[0]]
        share = _overlap_share(theirs, mine, cfg.sample_pitch_m)
        if share > cfg.max_clash:
            nxt.reasons.append(
                FabReason(
                    "hardware_clash",
                    f"joint {nxt.name}: its servo and frame overlap joint {m.name}'s hinge frame by "
                    f"{share:.0%} inside {m.child} (segment too short for two servos; "
                    f"allowed {cfg.max_clash:.0%})",
                    nxt.name,
                )
            )
    return mounts
