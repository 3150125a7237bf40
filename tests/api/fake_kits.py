"""A stand-in kit builder for the job tests: instant, deterministic, with progress."""

from __future__ import annotations

import time
from dataclasses import dataclass

from backend.compiler import Reason
from backend.design import Design


@dataclass(frozen=True)
class FakeKit:
    design: Design
    reasons: tuple[Reason, ...]

    @property
    def rejected(self) -> bool:
        return bool(self.reasons)

    def to_zip_bytes(self) -> bytes:
        return b"PK-fake-kit:" + self.design.to_json().encode()


class FakeBuilder:
    """Reports ``stages`` (``pause_s`` apart), then returns a kit; rejects designs with
    exactly one segment (a reason naming it). ``calls`` counts the builds."""

    def __init__(
        self, *, stages: tuple[str, ...] = ("compile", "fit", "mesh"), pause_s: float = 0.02
    ) -> None:
        self.stages = stages
        self.pause_s = pause_s
        self.calls = 0

    def __call__(self, design: Design, *, progress=None) -> FakeKit:
        self.calls += 1
        for stage in self.stages:
            if progress is not None:
                progress(stage, 0.0)
            time.sleep(self.pause_s)
        if design.n_joints == 1:
            return FakeKit(
                design, (Reason("servo_not_enclosed", "a0_s0 is too thin for its servo", ("a0_s0",)),)
            )
        return FakeKit(design, ())
