"""The typed design model: a root (hub + five spokes) and one appendage per built spoke.

Conventions (stated once, used everywhere):

- Appendage ``a`` grows from the ``a``-th *built* spoke in spoke-index order.
- A spoke is built iff its activation is > 0; if none is, the spoke with the largest
  activation is built (ties: the lowest index), so a design always has an appendage.
- Segment ``k`` of an appendage comes with the joint before it (joint ``k`` sits at the
  tip of the spoke for ``k = 0``, else at the far end of segment ``k - 1``).
- ``topology`` is the tuple of segment counts per appendage, sorted from most to fewest.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field, fields
from typing import Any

from backend.design._space import (
    HINGE_AXES,
    HUB_PARAMS,
    MAX_SEGMENTS,
    N_SPOKES,
    SEGMENT_PARAMS,
    SPOKE_PARAMS,
    ParamSpec,
)

DESIGN_FORMAT = "morpho.design/1"
"""The ``format`` tag written into design JSON."""
MAX_JSON_BYTES = 256 * 1024
"""Largest design JSON accepted (a 25-segment design is about 8 KB)."""


class DesignError(ValueError):
    """A design that breaks the design space; the message names the offending field."""


def _check_number(path: str, spec: ParamSpec, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise DesignError(f"{path}: expected a number, got {type(value).__name__}")
    v = float(value)
    if not math.isfinite(v):
        raise DesignError(f"{path}: must be finite, got {v}")
    if not spec.low <= v <= spec.high:
        raise DesignError(f"{path} = {v:g} is out of range [{spec.low:g}, {spec.high:g}]")
    return v


def _check_fields(path: str, obj: Any, specs: tuple[ParamSpec, ...]) -> None:
    for spec in specs:
        value = getattr(obj, spec.name)
        if spec.kind == "categorical":
            if value not in HINGE_AXES:
                raise DesignError(f"{path}.{spec.name}: expected one of {HINGE_AXES}, got {value!r}")
        else:
            _check_number(f"{path}.{spec.name}", spec, value)


@dataclass(frozen=True)
class Hub:
    """The flat elliptical disc at the root's centre (hub plane = world xy, normal +z)."""

    aspect: float
    """Length over width of the ellipse (x over y): 1 round, 3 three times as long."""
    ring_fraction: float
    """Where the spoke feet sit, as a fraction of the way from the centre to the rim."""
    radius_m: float
    """Hub radius along y; the x semi-axis is ``radius_m * aspect``."""
    infill: float
    """Material the hub carries: 1 a thin frame between the spoke feet, 4 a thick solid."""

    def __post_init__(self) -> None:
        _check_fields("hub", self, HUB_PARAMS)


@dataclass(frozen=True)
class Spoke:
    """One of the root's five spokes (with the web it shares with its built neighbours)."""

    azimuth_rad: float
    """Angle about +z from +x where the spoke leaves the hub."""
    activation: float
    """The spoke is built iff > 0."""
    elevation: float
    """Tilt out of the hub plane: the z-component of the spoke's unit direction."""
    radius_m: float
    """Radius at the foot; the spoke narrows toward its tip."""
    length_m: float
    """Distance from the hub centre to the spoke tip (foot-to-tip clamped to 3.5-16 cm)."""
    web_radius: float
    """Web thickness relative to the thinner of the two spokes it joins."""
    web_reach: float
    """How far along the spoke (foot 0, tip 1) the web extends."""

    def __post_init__(self) -> None:
        _check_fields("spoke", self, SPOKE_PARAMS)


@dataclass(frozen=True)
class Segment:
    """One rigid segment of an appendage, with the joint before it.

    The segment frame: +x along the segment (joint to far end), +y across its width
    (side), +z across its depth (face).
    """

    yaw_bend_rad: float
    """Rest turn toward the side (about the previous segment's depth axis)."""
    hinge_axis: str
    """``lateral`` (axis along the previous width: folds toward the face) or ``normal``."""
    pitch_bend_rad: float
    """Rest turn toward the face (about the previous segment's width axis)."""
    length_m: float
    """Segment length; the distance from this joint to the next."""
    asymmetry: float
    """Lopsidedness: the body leans to one side near the joint and the other further on."""
    gain: float
    """Strength of the surface bulges and dents."""
    lobe: float
    """Size of the pad two thirds of the way along, relative to the local cross-section."""
    phase_rad: float
    """Where along the segment the bulges and dents fall."""
    width_m: float
    """Side-to-side size of the cross-section at the joint (full width)."""
    depth_m: float
    """Face-to-face size of the cross-section at the joint (full depth)."""
    taper: float
    """Far-end scale of the cross-section (<1 narrows, >1 widens)."""
    twist_rad: float
    """Rotation of the cross-section about the long axis, from 0 at the joint to this."""

    def __post_init__(self) -> None:
        _check_fields("segment", self, SEGMENT_PARAMS)


@dataclass(frozen=True)
class Design:
    """One design: a root of 39 numbers and 1-5 appendages of 1+ segments, ≤ 25 in all."""

    hub: Hub
    spokes: tuple[Spoke, ...]
    """Exactly five spokes."""
    appendages: tuple[tuple[Segment, ...], ...]
    """One chain of segments per built spoke, in spoke-index order."""
    meta: dict[str, Any] = field(default_factory=dict, compare=False, hash=False)
    """Free-form provenance (seed, source); not part of the design's identity."""

    def __post_init__(self) -> None:
        if len(self.spokes) != N_SPOKES:
            raise DesignError(f"spokes: expected {N_SPOKES} spokes, got {len(self.spokes)}")
        built = self.built_spokes
        if len(self.appendages) != len(built):
            raise DesignError(
                f"appendages: {len(built)} spoke(s) are built (activation > 0) so the design "
                f"needs {len(built)} appendage(s), got {len(self.appendages)}"
            )
        for a, chain in enumerate(self.appendages):
            if len(chain) == 0:
                raise DesignError(f"appendages[{a}].segments: an appendage needs ≥ 1 segment")
        if self.n_joints > MAX_SEGMENTS:
            raise DesignError(f"appendages: {self.n_joints} segments in all, at most {MAX_SEGMENTS} allowed")

    # ----- rules -------------------------------------------------------------------------
    @property
    def built_spokes(self) -> tuple[int, ...]:
        """Indices of built spokes: activation > 0, else the single largest activation."""
        built = tuple(i for i, s in enumerate(self.spokes) if s.activation > 0)
        if built:
            return built
        best = max(range(N_SPOKES), key=lambda i: (self.spokes[i].activation, -i))
        return (best,)

    def web_reach(self, i: int, j: int) -> float:
        """Reach of the web between spokes ``i`` and ``j``: the smaller of their two."""
        return min(self.spokes[i].web_reach, self.spokes[j].web_reach)

    @property
    def n_appendages(self) -> int:
        return len(self.appendages)

    @property
    def n_joints(self) -> int:
        """Number of joints (= segments) in the whole design."""
        return sum(len(c) for c in self.appendages)

    @property
    def topology(self) -> tuple[int, ...]:
        """Segment counts per appendage, sorted from most to fewest, e.g. (3, 3, 2, 2, 2)."""
        return tuple(sorted((len(c) for c in self.appendages), reverse=True))

    def canonical(self) -> Design:
        """The same body with its spokes in canonical order: built spokes first, longest
        appendage first (ties by azimuth), then unbuilt spokes by azimuth.

        Spoke indices carry no geometry: the compiler orders feet, struts and webs by
        azimuth, and appendage k hangs from the k-th built spoke, so permuting spokes
        together with their appendages leaves the body as it was (tested voxel for voxel).
        One order per body takes that arbitrary choice out of the token sequence: the
        decoder then writes the appendages from the most segments to the fewest.
        """
        built = self.built_spokes
        chain_of = dict(zip(built, self.appendages, strict=True))
        first = sorted(built, key=lambda i: (-len(chain_of[i]), self.spokes[i].azimuth_rad, i))
        rest = sorted(
            (i for i in range(N_SPOKES) if i not in chain_of), key=lambda i: (self.spokes[i].azimuth_rad, i)
        )
        order = first + rest
        spokes = tuple(self.spokes[i] for i in order)
        # With no activation > 0 the one built spoke is the largest; it moves to index 0,
        # where the rule's tie-break (lowest index) also picks it.
        return Design(
            hub=self.hub,
            spokes=spokes,
            appendages=tuple(chain_of[i] for i in first),
            meta=dict(self.meta),
        )

    @property
    def appendage_length_m(self) -> float:
        """Total length of all segments."""
        return float(sum(s.length_m for c in self.appendages for s in c))

    # ----- JSON --------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON form: ``{"format", "hub", "spokes", "appendages": [{"segments"}]}``."""
        out: dict[str, Any] = {
            "format": DESIGN_FORMAT,
            "hub": asdict(self.hub),
            "spokes": [asdict(s) for s in self.spokes],
            "appendages": [{"segments": [asdict(s) for s in c]} for c in self.appendages],
        }
        if self.meta:
            out["meta"] = dict(self.meta)
        return out

    def to_json(self, *, indent: int | None = None) -> str:
        return json.dumps(self.to_dict(), indent=indent)

    @classmethod
    def from_dict(cls, data: Any) -> Design:
        """Build and validate a design; every error names the field (``appendages[1]...``)."""
        if not isinstance(data, dict):
            raise DesignError(f"design: expected a JSON object, got {type(data).__name__}")
        fmt = data.get("format", DESIGN_FORMAT)
        if fmt != DESIGN_FORMAT:
            raise DesignError(f"format: expected {DESIGN_FORMAT!r}, got {fmt!r}")
        unknown = set(data) - {"format", "hub", "spokes", "appendages", "meta"}
        if unknown:
            raise DesignError(f"design: unknown field(s) {sorted(unknown)}")
        hub = _build(Hub, data.get("hub"), "hub")
        spokes_raw = data.get("spokes")
        if not isinstance(spokes_raw, list):
            raise DesignError("spokes: expected a list of 5 spokes")
        if len(spokes_raw) != N_SPOKES:
            raise DesignError(f"spokes: expected {N_SPOKES} spokes, got {len(spokes_raw)}")
        spokes = tuple(_build(Spoke, s, f"spokes[{i}]") for i, s in enumerate(spokes_raw))
        apps_raw = data.get("appendages")
        if not isinstance(apps_raw, list):
            raise DesignError("appendages: expected a list")
        total = sum(len(a.get("segments", [])) if isinstance(a, dict) else 0 for a in apps_raw)
        if total > MAX_SEGMENTS:
            raise DesignError(f"appendages: {total} segments in all, at most {MAX_SEGMENTS} allowed")
        chains = []
        for a, app in enumerate(apps_raw):
            if not isinstance(app, dict) or not isinstance(app.get("segments"), list):
                raise DesignError(f"appendages[{a}]: expected an object with a 'segments' list")
            chains.append(
                tuple(
                    _build(Segment, s, f"appendages[{a}].segments[{k}]")
                    for k, s in enumerate(app["segments"])
                )
            )
        meta = data.get("meta") or {}
        if not isinstance(meta, dict):
            raise DesignError("meta: expected an object")
        return cls(hub=hub, spokes=spokes, appendages=tuple(chains), meta=meta)

    @classmethod
    def from_json(cls, text: str | bytes) -> Design:
        """Parse and validate design JSON; malformed text raises :class:`DesignError`."""
        if len(text) > MAX_JSON_BYTES:
            raise DesignError(f"design JSON is {len(text)} bytes, at most {MAX_JSON_BYTES} allowed")
        try:
            data = json.loads(text)
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise DesignError(f"design JSON does not parse: {exc}") from None
        return cls.from_dict(data)


def _build(cls: type, raw: Any, path: str) -> Any:
    if not isinstance(raw, dict):
        raise DesignError(f"{path}: expected an object, got {type(raw).__name__}")
    names = [f.name for f in fields(cls)]
    missing = [n for n in names if n not in raw]
    if missing:
        raise DesignError(f"{path}: missing field(s) {missing}")
    unknown = sorted(set(raw) - set(names))
    if unknown:
        raise DesignError(f"{path}: unknown field(s) {unknown}")
    try:
        return cls(**{n: raw[n] for n in names})
    except DesignError as exc:
        # The dataclass knows only its own kind ("segment.width_m"); put the full path on.
        msg = str(exc)
        head, _, rest = msg.partition(".")
        raise DesignError(f"{path}.{rest}" if rest else f"{path}: {msg}") from None
