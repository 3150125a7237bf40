"""Plain-language panels: the design summary and its decoded parameters."""

from __future__ import annotations

import math

from backend.design import Design
from backend.service import DesignView


def design_summary_md(view: DesignView, *, source: str = "") -> str:
    """Markdown of a design's view: topology, joints, validity and every reason."""
    d = view.design
    r = view.report
    size_cm = " × ".join(f"{100 * s:.1f}" for s in r.size_m)
    lines = [f"*{source}*", ""] if source else []
    lines += [
        f"**Topology** `{tuple(d.topology)}` · **appendages** {d.n_appendages} · **joints** {d.n_joints}",
        "",
        f"**Volume** {1e6 * r.volume_m3:.0f} cm³ · **appendage length** "
        f"{100 * r.appendage_length_m:.1f} cm · **size** {size_cm} cm",
        "",
    ]
    if r.valid:
        lines.append("**Valid**: yes, the body fits the grid and nothing intersects.")
    else:
        n = len(r.reasons)
        lines.append(f"**Valid**: no ({n} reason{'s' if n > 1 else ''})")
        lines += [f"- `{x.code}`: {x.message}" for x in r.reasons]
    return "\n".join(lines)


def walk_line_md(view: DesignView) -> str:
    """One line for the Explore tab: topology, joints and validity of the body on show."""
    r = view.report
    verdict = "valid" if r.valid else "not valid: " + ", ".join(x.code for x in r.reasons)
    return f"On show: topology `{r.topology}` · {r.n_joints} joints · {verdict}"


def _deg(rad: float) -> str:
    return f"{math.degrees(rad):.0f}°"


def design_parameters_md(design: Design) -> str:
    """Markdown tables of every decoded parameter: hub, spokes, and each appendage.

    At most seven columns a table (shape and look of a segment in two tables), so every
    table fits the side panel without scrolling sideways.
    """
    h = design.hub
    built = set(design.built_spokes)
    out = [
        f"**Hub** aspect {h.aspect:.2f} · ring {h.ring_fraction:.2f} · "
        f"radius {100 * h.radius_m:.1f} cm · infill {h.infill:.2f}",
        "",
        "| spoke | built | azim | elev | act | r cm | len cm |",
        "|---|---|---|---|---|---|---|",
    ]
    for i, s in enumerate(design.spokes):
        out.append(
            f"| {i} | {'yes' if i in built else '-'} | {_deg(s.azimuth_rad)} | {s.elevation:.2f} | "
            f"{s.activation:.2f} | {100 * s.radius_m:.1f} | {100 * s.length_m:.1f} |"
        )
    out += ["", "| spoke | web r | reach |", "|---|---|---|"]
    out += [f"| {i} | {s.web_radius:.2f} | {s.web_reach:.2f} |" for i, s in enumerate(design.spokes)]
    for a, chain in enumerate(design.appendages):
        out += [
            "",
            f"**Appendage {a}** (spoke {design.built_spokes[a]}, {len(chain)} segments)",
            "",
            "| k | hinge | yaw | pitch | len cm | w cm | d cm |",
            "|---|---|---|---|---|---|---|",
        ]
        out += [
            f"| {k} | {s.hinge_axis} | {_deg(s.yaw_bend_rad)} | {_deg(s.pitch_bend_rad)} | "
            f"{100 * s.length_m:.1f} | {100 * s.width_m:.1f} | {100 * s.depth_m:.1f} |"
            for k, s in enumerate(chain)
        ]
        out += ["", "| k | taper | twist | asym | gain | lobe | phase |", "|---|---|---|---|---|---|---|"]
        out += [
            f"| {k} | {s.taper:.2f} | {_deg(s.twist_rad)} | {s.asymmetry:.2f} | {s.gain:.2f} | "
            f"{s.lobe:.2f} | {_deg(s.phase_rad)} |"
            for k, s in enumerate(chain)
        ]
    return "\n".join(out)


BIG_CHANGE_VOLUME = 0.25
"""A slider step whose body's volume changes by more than this share (or whose topology
or joint count changes) is called out: the body on show was replaced, not morphed."""


def step_change_md(before: DesignView, after: DesignView) -> str:
    """One warning line when one slider step changed the body a lot, else ``""``."""
    a, b = before.report, after.report
    what = []
    if a.topology != b.topology:
        what.append(f"topology `{a.topology}` → `{b.topology}`")
    elif a.n_joints != b.n_joints:
        what.append(f"joints {a.n_joints} → {b.n_joints}")
    if a.volume_m3 > 0:
        dv = b.volume_m3 / a.volume_m3 - 1.0
        if abs(dv) > BIG_CHANGE_VOLUME:
            what.append(f"volume {100 * dv:+.0f} %")
    if not what:
        return ""
    return "⚠ **This step replaced the body** (" + ", ".join(what) + ")"
