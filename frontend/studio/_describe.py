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
    """Markdown tables of every decoded parameter: hub, spokes, and each appendage."""
    h = design.hub
    built = set(design.built_spokes)
    out = [
        f"**Hub** aspect {h.aspect:.2f} · ring {h.ring_fraction:.2f} · "
        f"radius {100 * h.radius_m:.1f} cm · infill {h.infill:.2f}",
        "",
        "| spoke | built | azim | act | elev | r cm | len cm | web r | reach |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for i, s in enumerate(design.spokes):
        out.append(
            f"| {i} | {'yes' if i in built else '-'} | {_deg(s.azimuth_rad)} | {s.activation:.2f} | "
            f"{s.elevation:.2f} | {100 * s.radius_m:.1f} | {100 * s.length_m:.1f} | {s.web_radius:.2f} | "
            f"{s.web_reach:.2f} |"
        )
    for a, chain in enumerate(design.appendages):
        out += [
            "",
            f"**Appendage {a}** (spoke {design.built_spokes[a]}, {len(chain)} segments)",
            "",
            "| k | hinge | yaw | pitch | len cm | w cm | d cm | taper | twist | asym | gain | lobe | phase |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        for k, s in enumerate(chain):
            out.append(
                f"| {k} | {s.hinge_axis} | {_deg(s.yaw_bend_rad)} | {_deg(s.pitch_bend_rad)} | "
                f"{100 * s.length_m:.1f} | {100 * s.width_m:.1f} | {100 * s.depth_m:.1f} | {s.taper:.2f} | "
                f"{_deg(s.twist_rad)} | {s.asymmetry:.2f} | {s.gain:.2f} | {s.lobe:.2f} | "
                f"{_deg(s.phase_rad)} |"
            )
    return "\n".join(out)
