"""Cheap geometric objectives: no physics, only the compiler and the motor fit check.

For demonstrations, teaching and tests. Both go through the first two rejection stages of
the pipeline (compile → motor fit), so the rejection landscape is the real one:

- ``reach``: the total appendage length (m) of a body whose every motor fits.
- ``topology-reach``: the mean tip reach (m, appendage tip to hub centre) of a body whose
  motors fit, less :data:`TOPOLOGY_PENALTY_M` per segment of difference between its
  topology and a target topology given in the run's config.

Tiers set the fit check's measuring lattice: ``screen`` 2 mm (about 0.1 s a design on
one core; over 8 sampled designs every joint's verdict and share equalled the 1 mm ones),
``full`` 1 mm, FAB's default (about 0.8 s).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from backend.compiler import CompiledDesign, compile_design
from backend.design import MAX_APPENDAGES, Design
from backend.evolution._fitness import Outcome, rejected
from backend.fabrication import FitConfig, plan_mounts

FIT_PITCH_M: dict[str, float] = {"screen": 0.002, "full": 0.001}
"""Fit-check lattice pitch per tier (see the module docstring for the measurement)."""
COMPILE_RESOLUTION = 32
"""Voxels per side for the validity check: the fit check reads the parts' SDFs, not the
voxels, and at 32³ (5 mm voxels) compiling costs ~16 ms against ~18 ms at 64³, with the
same validity on the designs we checked; the genome model reads 32³ too."""
TOPOLOGY_PENALTY_M = 0.05
"""Fitness lost per segment of L1 distance between the body's topology and the target
(sorted counts, padded with zeros to five): about one segment's length, so getting the
topology right is worth more than any reach gained by a wrong one."""


def _compile_stage(design: Design) -> tuple[CompiledDesign | None, Outcome | None]:
    """Compile; on failure the ``compile`` rejection, scored by the share of parts that
    no validity reason names."""
    try:
        compiled = compile_design(design, resolution=COMPILE_RESOLUTION)
    except ValueError as exc:  # the compiler raises ValueError on a body it cannot build
        return None, rejected("compile", 0.0, message=str(exc))
    if compiled.valid:
        return compiled, None
    named = {p for r in compiled.reasons for p in r.parts}
    n_parts = max(len(compiled.parts), 1)
    score = 1.0 - min(len(named), n_parts) / n_parts
    return None, rejected("compile", score, codes=sorted({r.code for r in compiled.reasons}))


def _fit_stage(compiled: CompiledDesign, tier: str) -> Outcome | None:
    """Motor fit; on failure the ``motor_fit`` rejection scored by the share of joints
    whose motor fits."""
    mounts = plan_mounts(compiled, config=FitConfig(sample_pitch_m=FIT_PITCH_M[tier]))
    fits = np.array([m.fits for m in mounts], dtype=bool)
    if fits.all():
        return None
    return rejected("motor_fit", float(fits.mean()), joints_fit=int(fits.sum()), joints=len(fits))


def reach(design: Design, *, tier: str = "screen") -> Outcome:
    """Total appendage length (m) of a body that compiles and whose motors all fit."""
    compiled, bad = _compile_stage(design)
    if bad is not None:
        return bad
    assert compiled is not None
    bad = _fit_stage(compiled, tier)
    if bad is not None:
        return bad
    length_m = design.appendage_length_m
    return Outcome(length_m, "ok", 1.0, {"appendage_length_m": length_m})


def tip_reach_m(compiled: CompiledDesign) -> np.ndarray:
    """(A,) distance from the hub centre (world origin) to each appendage's tip, m."""
    segs = compiled.skeleton.segments
    tips = {s.appendage: s.end_m for s in segs if s.index == s.count - 1}
    return np.array([np.linalg.norm(tips[a]) for a in sorted(tips)], dtype=np.float64)


def topology_distance(topology: Sequence[int], target: Sequence[int]) -> int:
    """L1 distance between two topologies (sorted most first, zero-padded to five)."""
    a = np.zeros(MAX_APPENDAGES, dtype=np.int64)
    b = np.zeros(MAX_APPENDAGES, dtype=np.int64)
    a[: len(topology)] = sorted(topology, reverse=True)
    b[: len(target)] = sorted(target, reverse=True)
    return int(np.abs(a - b).sum())


def topology_reach(design: Design, *, target: Sequence[int], tier: str = "screen") -> Outcome:
    """Mean tip reach (m) of a buildable body, less the topology penalty against ``target``."""
    compiled, bad = _compile_stage(design)
    if bad is not None:
        return bad
    assert compiled is not None
    bad = _fit_stage(compiled, tier)
    if bad is not None:
        return bad
    reach_m = float(tip_reach_m(compiled).mean())
    dist = topology_distance(design.topology, target)
    return Outcome(
        reach_m - TOPOLOGY_PENALTY_M * dist,
        "ok",
        1.0,
        {"tip_reach_m": reach_m, "topology_distance": dist},
    )
