"""Kit builds as jobs of the one job queue (kind ``kit.build``), for the API and the studio.

The job's result is JSON (``rejected``, ``reasons``, ``zip``: the kit zip's file name in
the job's run directory), so a finished build and its zip outlive the process that ran it.
A worker in the studio's or the API's own process hands the built :class:`Kit` to that
process's engine as well (:func:`set_kit_source`), so the studio shows it without a rebuild.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from backend.compiler import Reason
from backend.design import Design, DesignError
from backend.jobs import Job, JobContext, atomic_write, job_kind
from backend.service._stages import KitBuilder

KIT_BUILD = "kit.build"
"""The job kind of a kit build; params ``{"design": <design JSON>}``."""
KIT_ZIP = "kit.zip"
"""File name of the kit zip in the job's run directory."""

_source: KitBuilder | None = None


def set_kit_source(build: KitBuilder | None) -> None:
    """Kit jobs run in this process build through ``build`` (the engine's memoised
    :meth:`DesignService.kit`); None: through :func:`backend.fabrication.build_kit`."""
    global _source
    _source = build


def _builder() -> KitBuilder:
    if _source is not None:
        return _source
    from backend.fabrication import build_kit

    return build_kit


@job_kind(KIT_BUILD)
def build_kit_job(ctx: JobContext, params: Mapping[str, Any]) -> dict[str, object]:
    """Build the kit of ``params["design"]``; the zip goes to the run directory."""
    try:
        design = Design.from_dict(params["design"])
    except (KeyError, TypeError, DesignError) as exc:
        raise ValueError(f"kit.build params need a valid design: {exc}") from None

    def progress(stage: str, fraction: float) -> None:
        ctx.progress(stage, min(max(fraction, 0.0), 1.0))
        ctx.raise_if_cancelled()  # a build has no checkpoint: it stops at its next stage report

    kit = _builder()(design, progress=progress)
    if kit.rejected:
        return {"rejected": True, "reasons": [r.to_dict() for r in kit.reasons], "zip": None}
    data = kit.to_zip_bytes()

    def write(tmp: Path) -> None:
        tmp.write_bytes(data)

    atomic_write(ctx.run_dir / KIT_ZIP, write)
    return {"rejected": False, "reasons": [], "zip": KIT_ZIP, "zip_bytes": len(data)}


def job_reasons(job: Job) -> tuple[Reason, ...]:
    """Why a finished kit job's design cannot be built (empty unless rejected)."""
    rows = (job.result or {}).get("reasons") or []
    return tuple(Reason(str(r["code"]), str(r["message"]), tuple(r.get("parts", ()))) for r in rows)


def job_rejected(job: Job) -> bool:
    """A ``done`` kit job whose design the fabrication stage refused."""
    return job.state == "done" and bool((job.result or {}).get("rejected"))


def job_zip_path(job: Job) -> Path | None:
    """The finished kit zip of a ``done`` kit job, or None."""
    name = (job.result or {}).get("zip") if job.state == "done" else None
    return job.run_dir / str(name) if name else None
