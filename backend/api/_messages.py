"""The typed messages of the HTTP API, shared with the Viser studio (defined once, here).

Every request model validates its input fully and names the field and the problem, so
the API answers bad input with a 422 whose ``detail`` says what is wrong, and the studio
gives the same words when a person pastes a bad genome or uploads a bad design.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

import numpy as np
from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    GetCoreSchemaHandler,
    GetPydanticSchema,
    PlainSerializer,
    ValidationInfo,
    WithJsonSchema,
)
from pydantic_core import core_schema

from backend.compiler import MIN_API_RESOLUTION, STUDIO_RESOLUTION, CompileReport, Reason
from backend.design import MAX_JSON_BYTES, Design, DesignError
from backend.genome import LATENT_DIM
from backend.jobs import Job, JobState, Progress
from backend.service import Genome, unit_genome

KitJobState = Literal[JobState, "rejected"]
"""A kit job's state: the job's, with ``done`` split into ``done`` (built) and ``rejected``
(the fabrication stage refused the design; ``reasons`` say why)."""
MAX_REQUEST_BYTES = 2 * MAX_JSON_BYTES
"""Largest request body the API reads (a design JSON at its cap, with room to spare)."""


def _parse_design(raw: Any) -> Design:
    if isinstance(raw, Design):
        return raw
    try:
        return Design.from_dict(raw)
    except DesignError as exc:
        raise ValueError(str(exc)) from None


def _genome(z: list[float], info: ValidationInfo) -> np.ndarray:
    return unit_genome(z, name=info.field_name or "genome")


def _genome_schema(_source: Any, _handler: GetCoreSchemaHandler) -> core_schema.CoreSchema:
    # Strict numbers (JSON true or "0.5" are not), checked once into the engine's Genome.
    return core_schema.with_info_after_validator_function(
        _genome,
        core_schema.list_schema(core_schema.float_schema(strict=True)),
        serialization=core_schema.plain_serializer_function_ser_schema(
            lambda z: [float(v) for v in np.asarray(z)], return_schema=core_schema.list_schema()
        ),
    )


GenomeVector = Annotated[
    Genome,
    GetPydanticSchema(_genome_schema),
    WithJsonSchema(
        {"type": "array", "items": {"type": "number"}, "minItems": LATENT_DIM, "maxItems": LATENT_DIM}
    ),
]
"""32 finite numbers, not all zero: checked and projected onto S³¹ once, here, into the
engine's read-only (32,) genome (:func:`backend.service.unit_genome`); written as a list."""

DesignField = Annotated[
    Design,
    BeforeValidator(_parse_design),
    PlainSerializer(lambda d: d.to_dict(), return_type=dict),
    WithJsonSchema(
        {
            "type": "object",
            "description": "A design in the JSON form of `morpho sample` (format "
            "morpho.design/1: hub, spokes, appendages[].segments).",
        }
    ),
]
"""A design in its JSON form, validated by :meth:`Design.from_dict` (errors name the field)."""


class _Message(BaseModel):
    # Strict: JSON `true`, "yes", "128" and "0.5" are not numbers or booleans here.
    model_config = ConfigDict(extra="forbid", arbitrary_types_allowed=True, strict=True)


# ----- shared pieces ------------------------------------------------------------------------
# Reports and reasons are the compiler's own frozen types (CompileReport, Reason), job states
# and progress the job queue's (JobState, Progress): pydantic validates and documents them as is.


class GraphNode(_Message):
    kind: Literal["root", "joint"]
    position_m: list[float]
    axis: list[float]
    appendage: int
    segment: int


class KinematicGraphMsg(_Message):
    """Nodes (root first, then joints in appendage-major order) and parent → child edges."""

    nodes: list[GraphNode]
    edges: list[list[int]]


# ----- requests and responses ---------------------------------------------------------------
class GenomeMsg(_Message):
    """One genome; also the studio's "copy genome" text."""

    z: GenomeVector


class DecodeRequest(GenomeMsg):
    geometric_masking: bool = True
    """Mask tokens that would make the body leave the grid or overlap (always valid)."""


class DecodeResponse(_Message):
    design: DesignField
    report: CompileReport


class DesignRequest(_Message):
    design: DesignField


class EncodeRequest(DesignRequest):
    pass


class EncodeResponse(GenomeMsg):
    pass


class SlerpRequest(_Message):
    a: GenomeVector
    b: GenomeVector
    t: float = Field(ge=0.0, le=1.0, allow_inf_nan=False)
    """0 gives ``a``, 1 gives ``b``; in between, along the great circle."""


class SlerpResponse(GenomeMsg):
    pass


class CompileRequest(DesignRequest):
    resolution: int = Field(default=STUDIO_RESOLUTION, ge=MIN_API_RESOLUTION, le=STUDIO_RESOLUTION)
    """Voxels per side of the compile behind the report."""


class CompileResponse(_Message):
    report: CompileReport
    graph: KinematicGraphMsg


class KitRequest(DesignRequest):
    pass


class KitJobMsg(_Message):
    """A kit build started with ``POST /api/kits``."""

    id: str
    """The job's id: ``GET /api/jobs/{id}`` (and its events) show the same build."""
    state: KitJobState
    stage: str
    """The fabrication stage running (``compile``, ``fit``, ``mesh``, ``sweep``, ``carve``,
    ``check``, ``export``)."""
    fraction: float
    """Progress of that stage, 0-1."""
    reasons: list[Reason] = Field(default_factory=list)
    """Why the design cannot be built (``rejected``)."""
    error: str = ""
    """What went wrong (``failed``)."""
    zip_url: str | None = None
    """Where the kit zip is, once ``done``."""


class JobMsg(_Message):
    """A job of the one job queue (:class:`backend.jobs.Job`, less its server-side paths)."""

    id: str
    """32 lowercase hex digits."""
    kind: str
    """Registered kind, e.g. ``kit.build``."""
    state: JobState
    progress: Progress | None
    """The latest progress report (stage, fraction 0-1, message)."""
    params: dict[str, Any]
    result: dict[str, Any] | None
    """The job's JSON result once ``done``."""
    error: str | None
    """One line once ``failed``."""
    created_at: float
    """Unix time of submission, s."""
    started_at: float | None
    finished_at: float | None
    attempts: int
    """Runs started (a job re-queued after its worker died, or retried, counts each)."""
    cancel_requested: bool
    """A cancel is pending: the running job stops at its next checkpoint."""
    events_url: str
    """Its live events (server-sent events; reconnect with ``Last-Event-ID``)."""

    @classmethod
    def of(cls, job: Job) -> JobMsg:
        # Every field but events_url is the Job's own, read by name (no field-by-field copy).
        fields = {name: getattr(job, name) for name in cls.model_fields if name != "events_url"}
        return cls(**fields, events_url=f"/api/jobs/{job.id}/events")


class JobListResponse(_Message):
    jobs: list[JobMsg]
    """Newest first."""
    counts: dict[str, int]
    """Jobs per state in the whole store."""


class StageStatus(_Message):
    """Whether an optional stage (the genome model, fabrication) is available."""

    available: bool
    detail: str
    """What is loaded, or plainly why it is not."""


class HealthResponse(_Message):
    status: Literal["ok"] = "ok"
    version: str
    genome: StageStatus
    fabrication: StageStatus


class GalleryEntry(_Message):
    id: str
    """Stable name, e.g. ``a3-1`` (the second gallery design with three appendages)."""
    n_appendages: int
    topology: list[int]
    design: DesignField
    z: list[float] | None = None
    """The design's genome under the loaded model (absent without a model)."""


class GalleryResponse(_Message):
    entries: list[GalleryEntry]


class ErrorResponse(_Message):
    detail: str
    """One line naming the field and the problem."""
