"""The studio's engine room: one object that decodes, compiles, meshes and builds kits
for both the HTTP API and the Viser studio, so the two always show the same thing.

Results are memoised per design (designs are frozen and hashable) and per genome, which
makes a slerp slider that revisits a position, or a toggle that redraws the same body,
cost nothing. Two requests for the same unfinished result wait for one computation.
"""

from __future__ import annotations

import threading
import time
from collections import OrderedDict
from collections.abc import Callable, Hashable
from concurrent.futures import Future
from dataclasses import dataclass
from typing import Any, Generic, Protocol, TypeVar

import numpy as np

from backend.api._gallery import GalleryItem, load_gallery
from backend.api._messages import LATENT_DIM, check_genome
from backend.compiler import CompiledDesign, KinematicGraph, compile_design, part_mesh
from backend.design import Design

K = TypeVar("K", bound=Hashable)
V = TypeVar("V")

Progress = Callable[[str, float], None]
"""``progress(stage name, fraction done 0-1)``, as :func:`backend.fabrication.build_kit` takes."""


class _LRU(Generic[K, V]):
    """A thread-safe least-recently-used cache; concurrent misses on one key compute once."""

    def __init__(self, size: int) -> None:
        self._size = size
        self._done: OrderedDict[K, V] = OrderedDict()
        self._pending: dict[K, Future[V]] = {}
        self._lock = threading.Lock()

    def get_or_make(self, key: K, make: Callable[[], V]) -> V:
        with self._lock:
            if key in self._done:
                self._done.move_to_end(key)
                return self._done[key]
            fut = self._pending.get(key)
            owner = fut is None
            if owner:
                fut = self._pending[key] = Future()
        if not owner:
            return fut.result()
        try:
            value = make()
        except BaseException as exc:
            with self._lock:
                self._pending.pop(key, None)
            fut.set_exception(exc)
            raise
        with self._lock:
            self._pending.pop(key, None)
            self._done[key] = value
            while len(self._done) > self._size:
                self._done.popitem(last=False)
        fut.set_result(value)
        return value

    def peek(self, key: K) -> V | None:
        """The finished value for ``key``, or None (never computes)."""
        with self._lock:
            return self._done.get(key)


class GenomeModelLike(Protocol):
    """What the service needs of :class:`backend.genome.GenomeModel`."""

    def encode(self, designs: list[Design]) -> np.ndarray: ...

    def decode(
        self, z: np.ndarray, *, geometric_masking: bool = True, greedy: bool = True, seed: int | None = None
    ) -> list[Design]: ...


def load_genome_model(path: str | None = None) -> tuple[GenomeModelLike | None, str]:
    """The genome model at ``path`` (None: the shipped one in ``models/``) and a plain
    sentence saying what was loaded or why nothing was."""
    try:
        from backend.genome import GenomeModel
    except ImportError as exc:
        return None, f"The genome stage is not available in this install ({exc})."
    where = path or "models/ (the shipped checkpoint)"
    try:
        model = GenomeModel.load(path)
    except FileNotFoundError:
        return None, f"No trained genome model was found in {where}; genome tools are off."
    except (OSError, ValueError, RuntimeError, KeyError) as exc:
        return None, f"The genome model in {where} could not be loaded: {exc}"
    profile = getattr(getattr(model, "config", None), "profile", None)
    source = getattr(model, "source", None) or where
    what = f"the `{profile}` profile" if profile else type(model).__name__
    return model, f"Genome model loaded: {what}, from {source}."


def load_build_kit() -> tuple[Callable[..., Any] | None, str]:
    """:func:`backend.fabrication.build_kit` and a sentence, or None and why not."""
    try:
        from backend.fabrication import build_kit
    except ImportError as exc:
        return None, f"The fabrication stage is not available in this install ({exc})."
    return build_kit, "Kits are built by backend.fabrication.build_kit (same bytes as `morpho kit`)."


class GenomeUnavailableError(RuntimeError):
    """Raised by genome operations when no model is loaded; the message says why."""


class FabricationUnavailableError(RuntimeError):
    """Raised by kit operations when the fabrication stage is missing."""


@dataclass(frozen=True)
class ServiceConfig:
    """How the studio compiles and meshes designs for display."""

    resolution: int = 128
    """Voxels per side of the compile behind every report (``morpho compile``'s default,
    so the studio's validity verdict is the CLI's)."""
    view_pitch_m: float = 0.006
    """Lattice pitch of the display meshes, metres (coarser than the 4 mm CLI meshes:
    half the triangles and time, still smooth at studio zoom; see ``docs/studio.md``)."""
    cache_size: int = 320
    """Designs whose view (report, graph, meshes: about 1 MB each) and genomes whose
    decode are kept: a whole slerp track of 101 steps, and then some."""
    compile_cache_size: int = 8
    """Full compiles kept (each holds 128³ channels and labels, about 20 MB)."""
    kit_cache_size: int = 8
    """Kits kept in memory (each holds its meshes and zip bytes)."""
    max_kit_jobs: int = 64
    """Kit jobs remembered by the API (the oldest are forgotten first)."""
    prefetch: bool = True
    """Decode the positions the sliders can reach in the background (off: every slider
    step decodes on demand; the benchmark's cold rows)."""
    prefetch_batch: int = 8
    """Genomes decoded per batch by the background prefetcher: batching amortises the
    per-token cost (shipped checkpoint, 1 thread: 373 ms for one, 0.83 s for 4, 1.23 s for
    8), while an interactive decode waits for at most the batch in flight."""
    torch_threads: int = 1
    """torch intra-op threads for decoding. One is much faster than two for batch-1
    decoding on a 2-core machine that also compiles, meshes and serves (measured,
    ``docs/studio.md``)."""


@dataclass(frozen=True)
class DesignView:
    """What the studio shows of a design: the report, the graph and the display meshes."""

    design: Design
    report: dict[str, Any]
    """:meth:`CompiledDesign.report` at :attr:`ServiceConfig.resolution`."""
    graph: KinematicGraph
    parts: tuple[ViewPart, ...]
    """Display meshes, root first."""

    @property
    def valid(self) -> bool:
        return bool(self.report["valid"])


@dataclass(frozen=True)
class ViewPart:
    """One part's display mesh, in metres in the world frame (hub centre at the origin)."""

    name: str
    """``root`` or ``a{appendage}_s{segment}`` (the compiler's part name)."""
    appendage: int
    """Appendage index, −1 for the root."""
    segment: int
    """Segment index along the appendage, −1 for the root."""
    count: int
    """Segments in the part's appendage (0 for the root)."""
    vertices: np.ndarray
    """(V, 3) float32 vertex positions, metres."""
    faces: np.ndarray
    """(F, 3) uint32 triangles, outward winding."""


@dataclass
class KitJob:
    """A kit build started through the API; polled for progress, then downloaded."""

    id: str
    design: Design
    state: str = "queued"
    """``queued``, ``running``, ``done`` (the kit is built), ``rejected`` or ``failed``."""
    stage: str = ""
    """The fabrication stage running (``compile``, ``fit``, ``mesh``, ``sweep``, …)."""
    fraction: float = 0.0
    """Progress of that stage, 0-1."""
    kit: Any = None
    error: str = ""


class DesignService:
    """Decode, compile, mesh and kit designs (memoised); the one path of API and studio."""

    def __init__(
        self,
        config: ServiceConfig | None = None,
        *,
        genome: GenomeModelLike | None = None,
        genome_detail: str = "No genome model was given; genome tools are off.",
        build_kit: Callable[..., Any] | None = None,
        fabrication_detail: str = "No kit builder was given; kits are off.",
    ) -> None:
        self.config = config or ServiceConfig()
        self.genome = genome
        """The genome model, or None (then :attr:`genome_detail` says why)."""
        self.genome_detail = genome_detail
        self.build_kit_fn = build_kit
        self.fabrication_detail = fabrication_detail
        self._compiled: _LRU[Design, CompiledDesign] = _LRU(self.config.compile_cache_size)
        self._views: _LRU[Design, DesignView] = _LRU(self.config.cache_size)
        self._decoded: _LRU[tuple[bytes, bool], Design] = _LRU(self.config.cache_size)
        self._encoded: _LRU[Design, np.ndarray] = _LRU(self.config.cache_size)
        self._kits: _LRU[Design, Any] = _LRU(self.config.kit_cache_size)
        self._model_lock = threading.Lock()  # torch modules are not re-entrant across threads
        self._prefetch = _Prefetcher(self)
        self._jobs: OrderedDict[str, KitJob] = OrderedDict()
        self._jobs_lock = threading.Lock()
        self._job_pool: Any = None

    @classmethod
    def default(cls, *, model_path: str | None = None, config: ServiceConfig | None = None) -> DesignService:
        """The service as ``morpho studio`` runs it: shipped genome model and kit builder."""
        config = config or ServiceConfig()
        genome, gdetail = load_genome_model(model_path)
        if genome is not None:
            import torch

            torch.set_num_threads(config.torch_threads)
        kit, kdetail = load_build_kit()
        return cls(config, genome=genome, genome_detail=gdetail, build_kit=kit, fabrication_detail=kdetail)

    # ----- designs -------------------------------------------------------------------------
    def compile(self, design: Design) -> CompiledDesign:
        """The design compiled at :attr:`ServiceConfig.resolution` (memoised)."""
        return self._compiled.get_or_make(
            design, lambda: compile_design(design, resolution=self.config.resolution)
        )

    def view(self, design: Design) -> DesignView:
        """Report, graph and display meshes of ``design`` (memoised)."""
        return self._views.get_or_make(design, lambda: self._make_view(design))

    def view_parts(self, design: Design) -> tuple[ViewPart, ...]:
        """Display meshes of every part with volume, root first (memoised)."""
        return self.view(design).parts

    def cached_view(self, design: Design) -> DesignView | None:
        """The view of ``design`` if it was made already (never computes)."""
        return self._views.peek(design)

    def _make_view(self, design: Design) -> DesignView:
        cd = self.compile(design)
        out = []
        for p in cd.parts:
            m = part_mesh(p, pitch_m=self.config.view_pitch_m)
            if len(m.faces):
                out.append(
                    ViewPart(
                        name=p.name,
                        appendage=p.appendage,
                        segment=p.segment,
                        count=p.count,
                        vertices=np.asarray(m.vertices, dtype=np.float32),
                        faces=np.asarray(m.faces, dtype=np.uint32),
                    )
                )
        return DesignView(design=design, report=cd.report(), graph=cd.graph, parts=tuple(out))

    # ----- genomes -------------------------------------------------------------------------
    def _require_genome(self) -> GenomeModelLike:
        if self.genome is None:
            raise GenomeUnavailableError(self.genome_detail)
        return self.genome

    def decode(self, z: np.ndarray, *, geometric_masking: bool = True) -> Design:
        """Greedy decode of one genome (32,) (normalised onto S³¹ first; memoised)."""
        z = unit_genome(z)
        model = self._require_genome()

        def make() -> Design:
            self._prefetch.yield_to_interactive.set()
            try:
                with self._model_lock:
                    return model.decode(z[None], geometric_masking=geometric_masking, greedy=True)[0]
            finally:
                self._prefetch.yield_to_interactive.clear()

        return self._decoded.get_or_make((z.tobytes(), geometric_masking), make)

    def cached_decode(self, z: np.ndarray, *, geometric_masking: bool = True) -> Design | None:
        """The decoded design of ``z`` if known already (never decodes)."""
        return self._decoded.peek((unit_genome(z).tobytes(), geometric_masking))

    def prefetch(self, zs: np.ndarray, *, geometric_masking: bool = True, owner: object = None) -> None:
        """Decode and view the genomes ``zs`` (K, 32) in the background, in that order,
        replacing any earlier prefetch. The slerp track is prefetched this way, so moving
        the slider lands on finished bodies. ``owner`` names who asked (see
        :meth:`cancel_prefetch`)."""
        if self.genome is None or not self.config.prefetch:
            return
        self._prefetch.replace([unit_genome(z) for z in np.asarray(zs)], geometric_masking, owner=owner)

    def cancel_prefetch(self, *, owner: object = None) -> None:
        """Drop the genomes still waiting to be prefetched (the batch in flight finishes);
        with ``owner``, only if the waiting ones are that owner's (a closing tab)."""
        self._prefetch.cancel(owner)

    def close(self) -> None:
        """Stop the background prefetcher and wait for kit jobs (call before exiting)."""
        self._prefetch.close()
        if self._job_pool is not None:
            self._job_pool.shutdown(wait=True, cancel_futures=True)

    def prefetch_idle(self, timeout_s: float | None = None) -> bool:
        """Block until the prefetcher has nothing left to do; False on timeout."""
        return self._prefetch.wait_idle(timeout_s)

    def _decode_batch(self, zs: list[np.ndarray], geometric_masking: bool) -> None:
        """Decode several genomes in one batch into the cache (the prefetcher's step)."""
        model = self._require_genome()
        todo = [z for z in zs if self._decoded.peek((z.tobytes(), geometric_masking)) is None]
        if not todo:
            return
        with self._model_lock:
            designs = model.decode(np.stack(todo), geometric_masking=geometric_masking, greedy=True)
        for z, d in zip(todo, designs, strict=True):
            self._decoded.get_or_make((z.tobytes(), geometric_masking), lambda d=d: d)

    def encode(self, design: Design) -> np.ndarray:
        """The genome (32,) of ``design`` on S³¹ (memoised)."""
        model = self._require_genome()

        def make() -> np.ndarray:
            with self._model_lock:
                z = np.asarray(model.encode([design]), dtype=np.float64)[0]
            z.setflags(write=False)
            return z

        return self._encoded.get_or_make(design, make)

    def slerp(self, a: np.ndarray, b: np.ndarray, t: float) -> np.ndarray:
        """:func:`backend.genome.slerp` of two genomes (normalised first), (32,)."""
        return unit_genome(_genome_fn("slerp")(unit_genome(a), unit_genome(b), float(t)))

    def slerp4(self, corners: np.ndarray, u: float, v: float) -> np.ndarray:
        """:func:`backend.genome.slerp4`: the 2-D pad across four corner genomes (4, 32)."""
        c = np.stack([unit_genome(x) for x in np.asarray(corners, dtype=np.float64)])
        if c.shape != (4, LATENT_DIM):
            raise ValueError(f"the pad needs 4 corner genomes, got {len(c)}")
        return unit_genome(_genome_fn("slerp4")(c, float(u), float(v)))

    def random_genome(self, rng: np.random.Generator) -> np.ndarray:
        """:func:`backend.genome.random_genome`: uniform on S³¹."""
        return unit_genome(_genome_fn("random_genome")(rng))

    def gallery(self) -> tuple[GalleryItem, ...]:
        """The shipped gallery designs."""
        return load_gallery()

    # ----- kits ----------------------------------------------------------------------------
    def kit(self, design: Design, *, progress: Progress | None = None) -> Any:
        """The fabrication kit of ``design`` (memoised; ``progress`` sees a fresh build)."""
        if self.build_kit_fn is None:
            raise FabricationUnavailableError(self.fabrication_detail)
        build = self.build_kit_fn
        return self._kits.get_or_make(design, lambda: build(design, progress=progress))

    def start_kit_job(self, design: Design) -> KitJob:
        """Queue a kit build (one at a time, in a background thread) and return its job."""
        if self.build_kit_fn is None:
            raise FabricationUnavailableError(self.fabrication_detail)
        import uuid
        from concurrent.futures import ThreadPoolExecutor

        job = KitJob(id=uuid.uuid4().hex, design=design)
        with self._jobs_lock:
            if self._job_pool is None:
                self._job_pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="kit-job")
            self._jobs[job.id] = job
            while len(self._jobs) > self.config.max_kit_jobs:
                self._jobs.popitem(last=False)
        self._job_pool.submit(self._run_kit_job, job)
        return job

    def kit_job(self, job_id: str) -> KitJob | None:
        """The job with this id, or None (unknown, or dropped as one of the oldest)."""
        with self._jobs_lock:
            return self._jobs.get(job_id)

    def _run_kit_job(self, job: KitJob) -> None:
        def progress(stage: str, fraction: float) -> None:
            job.stage, job.fraction = stage, fraction

        job.state = "running"
        try:
            job.kit = self.kit(job.design, progress=progress)
            job.state = "rejected" if job.kit.rejected else "done"
        except Exception as exc:  # reported through the job, not lost in a thread
            job.error, job.state = f"{type(exc).__name__}: {exc}", "failed"

    def cached_kit(self, design: Design) -> Any | None:
        """The kit of ``design`` if one was built already (never builds)."""
        return self._kits.peek(design)


class _Prefetcher:
    """A background thread that decodes (in small batches) and views a list of genomes,
    the most recent list replacing the last; it pauses while an interactive decode waits."""

    def __init__(self, service: DesignService) -> None:
        self._service = service
        self._cv = threading.Condition()
        self._todo: list[np.ndarray] = []
        self._masking = True
        self._busy = False
        self._closed = False
        self._owner: object = None
        self._thread: threading.Thread | None = None
        self.yield_to_interactive = threading.Event()
        self.done = 0
        """Genomes prefetched so far."""
        self.last_error: BaseException | None = None
        """The last failure (a prefetch is a guess: failures are kept, not raised)."""

    def cancel(self, owner: object) -> None:
        with self._cv:
            if owner is None or owner is self._owner:
                self._todo = []
                self._cv.notify_all()

    def replace(self, zs: list[np.ndarray], masking: bool, *, owner: object = None) -> None:
        with self._cv:
            if self._closed:
                return
            self._owner = owner
            self._todo = list(zs)
            self._masking = masking
            if self._thread is None:
                self._thread = threading.Thread(target=self._run, name="studio-prefetch", daemon=True)
                self._thread.start()
            self._cv.notify_all()

    def wait_idle(self, timeout_s: float | None) -> bool:
        with self._cv:
            return self._cv.wait_for(lambda: not self._todo and not self._busy, timeout=timeout_s)

    def close(self, timeout_s: float = 30.0) -> None:
        """Drop what is left and wait for the batch in flight (a thread killed inside torch
        at interpreter exit aborts the process)."""
        with self._cv:
            self._closed = True
            self._todo = []
            self._cv.notify_all()
        if self._thread is not None:
            self._thread.join(timeout_s)

    def _run(self) -> None:
        svc = self._service
        while True:
            with self._cv:
                self._cv.wait_for(lambda: bool(self._todo) or self._closed)
                if self._closed:
                    return
                n = svc.config.prefetch_batch
                batch, self._todo = self._todo[:n], self._todo[n:]
                masking = self._masking
                self._busy = True
            try:
                while self.yield_to_interactive.is_set():
                    time.sleep(0.005)
                svc._decode_batch(batch, masking)
                for z in batch:
                    if self.yield_to_interactive.is_set():
                        time.sleep(0.005)
                    svc.view(svc.decode(z, geometric_masking=masking))
                self.done += len(batch)
            except Exception as exc:  # the interactive path meets the same error and reports it
                self.last_error = exc
            finally:
                with self._cv:
                    self._busy = False
                    self._cv.notify_all()


def _genome_fn(name: str) -> Callable[..., Any]:
    try:
        import backend.genome as genome
    except ImportError as exc:
        raise GenomeUnavailableError(f"the genome stage is not available ({exc})") from None
    fn = getattr(genome, name, None)
    if fn is None:
        raise GenomeUnavailableError(f"backend.genome has no {name}() in this install")
    return fn


def unit_genome(z: Any) -> np.ndarray:
    """``z`` as a read-only float64 unit vector (32,); ``ValueError`` names the problem."""
    arr = np.asarray(z, dtype=np.float64).reshape(-1)
    if arr.shape != (LATENT_DIM,):
        raise ValueError(f"expected {LATENT_DIM} numbers, got {arr.size}")
    out = np.asarray(check_genome(arr.tolist()), dtype=np.float64)
    out.setflags(write=False)
    return out
