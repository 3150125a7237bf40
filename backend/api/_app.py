"""The HTTP API (FastAPI): genomes and designs in, designs, reports and kits out.

Every route takes and returns the typed messages of :mod:`backend.api._messages`.
Bad input gets a 4xx whose ``detail`` is one line naming the field and the problem:
422 for a malformed body or an invalid design or genome, 404 for an unknown id, 413
for a body over :data:`MAX_REQUEST_BYTES`, 401 for a missing or wrong token. A missing
optional stage (no genome model, no fabrication) gets a 503 that says so. Heavy routes
are plain ``def`` functions, so FastAPI runs them in its thread pool, off the event loop.
"""

from __future__ import annotations

import hmac
import importlib.metadata
import json
from collections.abc import Awaitable, Callable
from typing import Any

from fastapi import Depends, FastAPI, HTTPException, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse, Response
from fastapi.security import APIKeyHeader

from backend.api._messages import (
    MAX_REQUEST_BYTES,
    CompileRequest,
    CompileResponse,
    DecodeRequest,
    DecodeResponse,
    DesignReport,
    DesignRequest,
    EncodeRequest,
    EncodeResponse,
    ErrorResponse,
    GalleryEntry,
    GalleryResponse,
    HealthResponse,
    KinematicGraphMsg,
    KitJobMsg,
    KitRequest,
    ReasonMsg,
    SlerpRequest,
    SlerpResponse,
    StageStatus,
)
from backend.api._service import (
    DesignService,
    DesignView,
    FabricationUnavailableError,
    GenomeUnavailableError,
)
from backend.compiler import compile_design

TOKEN_HEADER = "x-morpho-token"
"""Header carrying the access token (``Authorization: Bearer …`` and ``?token=`` work too)."""
_ERRORS: dict[int | str, dict[str, Any]] = {
    code: {"model": ErrorResponse} for code in (401, 404, 409, 413, 422, 503)
}


def _version() -> str:
    try:
        return importlib.metadata.version("morphostudio")
    except importlib.metadata.PackageNotFoundError:
        return "unknown"


def _loc(loc: tuple[Any, ...]) -> str:
    parts = [str(p) for p in loc if p != "body"]
    out = ""
    for p in parts:
        out += f"[{p}]" if p.isdigit() else (f".{p}" if out else p)
    return out


def _one_line(err: dict[str, Any]) -> str:
    kind, loc, msg = err.get("type", ""), tuple(err.get("loc", ())), str(err.get("msg", ""))
    if kind == "json_invalid":
        return f"request body is not valid JSON: {err.get('ctx', {}).get('error', msg)}"
    if kind == "missing" and loc == ("body",):
        return "request body is missing (expected a JSON object)"
    msg = msg.removeprefix("Value error, ")
    where = _loc(loc)
    if kind == "extra_forbidden":
        return f"{where}: unknown field"
    return f"{where}: {msg}" if where else msg


def _token_of(scope: dict[str, Any]) -> str | None:
    headers = {k.decode("latin-1").lower(): v.decode("latin-1") for k, v in scope.get("headers", [])}
    if TOKEN_HEADER in headers:
        return headers[TOKEN_HEADER]
    auth = headers.get("authorization", "")
    if auth.lower().startswith("bearer "):
        return auth[7:].strip()
    from urllib.parse import parse_qs

    q = parse_qs(scope.get("query_string", b"").decode("latin-1"))
    return q["token"][0] if "token" in q else None


class _Guard:
    """ASGI middleware: the access token on every ``/api`` call, and the body-size cap.

    The body is read here, at most ``max_body + 1`` bytes of it, so that an oversize
    upload is refused without being buffered whole (whatever its Content-Length says).
    """

    def __init__(self, app: Callable[..., Awaitable[None]], *, token: str | None, max_body: int) -> None:
        self.app = app
        self.token = token
        self.max_body = max_body

    async def _reply(self, send, status: int, detail: str) -> None:
        body = json.dumps({"detail": detail}).encode()
        headers = [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode())]
        if status == 401:
            headers.append((b"www-authenticate", b"Bearer"))
        await send({"type": "http.response.start", "status": status, "headers": headers})
        await send({"type": "http.response.body", "body": body})

    async def __call__(self, scope, receive, send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        if self.token is not None and scope["path"].startswith("/api"):
            given = _token_of(scope)
            if given is None or not hmac.compare_digest(given.encode(), self.token.encode()):
                what = "missing" if given is None else "wrong"
                await self._reply(send, 401, f"access token {what}: send it as the {TOKEN_HEADER} header")
                return
        length = dict(scope.get("headers", [])).get(b"content-length")
        if length is not None and length.isdigit() and int(length) > self.max_body:
            await self._reply(
                send, 413, f"request body is {int(length)} bytes, at most {self.max_body} allowed"
            )
            return
        chunks: list[bytes] = []
        size = 0
        more = True
        while more:
            msg = await receive()
            if msg["type"] == "http.disconnect":
                return
            chunk = msg.get("body", b"")
            size += len(chunk)
            if size > self.max_body:
                await self._reply(send, 413, f"request body is over {self.max_body} bytes")
                return
            chunks.append(chunk)
            more = msg.get("more_body", False)
        body = b"".join(chunks)
        sent = False

        async def replay():
            nonlocal sent
            if not sent:
                sent = True
                return {"type": "http.request", "body": body, "more_body": False}
            return await receive()

        await self.app(scope, replay, send)


def create_app(
    service: DesignService, *, token: str | None = None, max_body_bytes: int = MAX_REQUEST_BYTES
) -> FastAPI:
    """The API over ``service``; with ``token``, every ``/api`` call must present it."""
    # The guard middleware checks the token; this dependency only declares it in the
    # OpenAPI schema, so that /docs offers an "Authorize" box for it.
    deps = [Depends(APIKeyHeader(name=TOKEN_HEADER, auto_error=False))] if token is not None else []
    app = FastAPI(
        title="Morphostudio API",
        version=_version(),
        summary="Decode genomes, compile designs and download robot kits.",
        responses=_ERRORS,
        dependencies=deps,
    )
    app.add_middleware(_Guard, token=token, max_body=max_body_bytes)

    @app.exception_handler(RequestValidationError)
    async def _invalid(_: Request, exc: RequestValidationError) -> JSONResponse:
        return JSONResponse({"detail": "; ".join(_one_line(e) for e in exc.errors())}, status_code=422)

    @app.exception_handler(GenomeUnavailableError)
    @app.exception_handler(FabricationUnavailableError)
    async def _unavailable(_: Request, exc: RuntimeError) -> JSONResponse:
        return JSONResponse({"detail": str(exc)}, status_code=503)

    @app.get("/api/health", response_model=HealthResponse)
    def health() -> HealthResponse:
        """Liveness, and which optional stages are available."""
        return HealthResponse(
            version=_version(),
            genome=StageStatus(available=service.genome is not None, detail=service.genome_detail),
            fabrication=StageStatus(
                available=service.build_kit_fn is not None, detail=service.fabrication_detail
            ),
        )

    @app.post("/api/genomes/decode", response_model=DecodeResponse)
    def decode(req: DecodeRequest) -> DecodeResponse:
        """Greedy grammar-masked decode of ``z`` (normalised onto S³¹), with its report."""
        design = service.decode(req.z, geometric_masking=req.geometric_masking)
        return DecodeResponse(design=design, report=DesignReport(**service.compile(design).report()))

    @app.post("/api/genomes/encode", response_model=EncodeResponse)
    def encode(req: EncodeRequest) -> EncodeResponse:
        """The genome of a design (a unit vector of 32 numbers)."""
        return EncodeResponse(z=service.encode(req.design).tolist())

    @app.post("/api/genomes/slerp", response_model=SlerpResponse)
    def slerp_route(req: SlerpRequest) -> SlerpResponse:
        """The point a fraction ``t`` of the way from ``a`` to ``b`` along the great circle."""
        return SlerpResponse(z=service.slerp(req.a, req.b, req.t).tolist())

    @app.post("/api/designs/compile", response_model=CompileResponse)
    def compile_route(req: CompileRequest) -> CompileResponse:
        """The compiler's report and kinematic graph."""
        if req.resolution == service.config.resolution:
            cd = service.compile(req.design)
        else:
            cd = compile_design(req.design, resolution=req.resolution)
        return CompileResponse(
            report=DesignReport(**cd.report()), graph=KinematicGraphMsg(**cd.graph.to_dict())
        )

    @app.post(
        "/api/designs/mesh",
        response_class=Response,
        responses={200: {"content": {"model/gltf-binary": {}}, "description": "display meshes (GLB)"}},
    )
    def mesh_route(req: DesignRequest) -> Response:
        """The studio's display meshes of a design as one binary glTF: a node per part
        (``root``, ``a{appendage}_s{segment}``), metres, world frame, +z up."""
        return Response(view_glb(service.view(req.design)), media_type="model/gltf-binary")

    @app.post(
        "/api/designs/kit",
        response_class=Response,
        responses={200: {"content": {"application/zip": {}}, "description": "the kit zip"}},
    )
    def kit_route(req: KitRequest) -> Response:
        """The kit zip of a design: the same bytes as ``morpho kit DESIGN.json --out kit.zip``."""
        kit = service.kit(req.design)
        if kit.rejected:
            raise HTTPException(422, "the design cannot be built: " + "; ".join(_reason_text(kit.reasons)))
        return Response(
            kit.to_zip_bytes(),
            media_type="application/zip",
            headers={"Content-Disposition": 'attachment; filename="kit.zip"'},
        )

    @app.post("/api/kits", response_model=KitJobMsg, status_code=202)
    def start_kit(req: KitRequest) -> KitJobMsg:
        """Start a kit build in the background; poll ``GET /api/kits/{id}`` for progress."""
        return _job_msg(service.start_kit_job(req.design))

    def _job(job_id: str) -> Any:
        job = service.kit_job(job_id)
        if job is None:
            raise HTTPException(404, f"unknown kit job id {job_id!r}")
        return job

    @app.get("/api/kits/{job_id}", response_model=KitJobMsg)
    def kit_status(job_id: str) -> KitJobMsg:
        """State and progress of a kit build."""
        return _job_msg(_job(job_id))

    @app.get(
        "/api/kits/{job_id}/zip",
        response_class=Response,
        responses={200: {"content": {"application/zip": {}}, "description": "the kit zip"}, 409: {}},
    )
    def kit_job_zip(job_id: str) -> Response:
        """The finished kit's zip (409 while it builds, 422 if the design was rejected)."""
        job = _job(job_id)
        if job.state in ("queued", "running"):
            raise HTTPException(409, f"kit job {job_id} is {job.state} ({job.stage or 'waiting'})")
        if job.state == "failed":
            raise HTTPException(422, f"kit job {job_id} failed: {job.error}")
        if job.state == "rejected":
            raise HTTPException(
                422, "the design cannot be built: " + "; ".join(_reason_text(job.kit.reasons))
            )
        return Response(
            job.kit.to_zip_bytes(),
            media_type="application/zip",
            headers={"Content-Disposition": 'attachment; filename="kit.zip"'},
        )

    @app.get("/api/gallery", response_model=GalleryResponse)
    def gallery() -> GalleryResponse:
        """The shipped gallery: valid designs of each appendage count, with their genomes."""
        return GalleryResponse(entries=[_entry(service, g) for g in service.gallery()])

    @app.get("/api/gallery/{entry_id}", response_model=GalleryEntry)
    def gallery_entry(entry_id: str) -> GalleryEntry:
        """One gallery design by id (e.g. ``a3-0``)."""
        for g in service.gallery():
            if g.id == entry_id:
                return _entry(service, g)
        ids = ", ".join(g.id for g in service.gallery())
        raise HTTPException(404, f"unknown gallery id {entry_id!r}; known ids: {ids}")

    return app


def view_glb(view: DesignView) -> bytes:
    """The display meshes of ``view`` as GLB bytes (one named node per part)."""
    import trimesh

    scene = trimesh.Scene()
    for p in view.parts:
        scene.add_geometry(
            trimesh.Trimesh(p.vertices, p.faces, process=False), geom_name=p.name, node_name=p.name
        )
    return scene.export(file_type="glb")


def _job_msg(job: Any) -> KitJobMsg:
    reasons = []
    if job.state == "rejected":
        reasons = [
            ReasonMsg(code=r.code, message=r.message, parts=[p for p in [r.joint] if p])
            for r in job.kit.reasons
        ]
    return KitJobMsg(
        id=job.id,
        state=job.state,
        stage=job.stage,
        fraction=job.fraction,
        reasons=reasons,
        error=job.error,
        zip_url=f"/api/kits/{job.id}/zip" if job.state == "done" else None,
    )


def _reason_text(reasons: Any) -> list[str]:
    """``code: message`` of each fabrication reason (``FabReason``)."""
    return [f"{r.code}: {r.message}" for r in reasons]


def _entry(service: DesignService, g: Any) -> GalleryEntry:
    z = service.encode(g.design).tolist() if service.genome is not None else None
    return GalleryEntry(
        id=g.id, n_appendages=g.design.n_appendages, topology=list(g.design.topology), design=g.design, z=z
    )
