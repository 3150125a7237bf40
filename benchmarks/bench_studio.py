"""Studio latency: p50/p95 of one slerp step (decode + compile + mesh for display).

Measured from two places over the same slider positions:

- **API client**: a real HTTP client on loopback against the API served by uvicorn, one
  step = ``POST /api/genomes/slerp`` → ``/api/genomes/decode`` (design + 128³ report) →
  ``/api/designs/mesh`` (display meshes, GLB).
- **studio update path**: a live studio session (a websocket client is connected, so
  every scene message is really serialised and sent): ``session.set_t(t)`` until the new
  body has been drawn (decode, compile, mesh, scene push).

Each row is run cold (``prefetch`` off, every position decoded on demand) and with the
studio's own strategy (the whole slider track prefetched in the background, then the
slider moved along it). The model is the shipped one (``models/``) if present, else a
``tiny``-profile model with random weights, said so in the header.
Run: ``make bench-studio`` (or ``python benchmarks/bench_studio.py --steps 25``).
"""

from __future__ import annotations

import argparse
import os
import platform
import threading
import time

import numpy as np

from frontend.headless import CHROMIUM, CHROMIUM_ARGS


def _model(which: str):
    import torch

    from backend.genome import GenomeModel

    torch.set_num_threads(1)  # as the studio runs (ServiceConfig.torch_threads)
    if which == "tiny":
        from backend.genome import get_config
        from backend.genome._net import GenomeNet

        torch.manual_seed(0)
        return GenomeModel(GenomeNet(get_config("tiny"))), "tiny profile, random weights"
    try:
        m = GenomeModel.load(None if which == "shipped" else which)
        return m, f"{m.source}"
    except FileNotFoundError:
        torch.manual_seed(0)
        from backend.genome import get_config
        from backend.genome._net import GenomeNet

        return GenomeModel(GenomeNet(get_config("tiny"))), "NO shipped model: tiny profile, random weights"


def _stats(ms: list[float]) -> tuple[float, float]:
    return float(np.percentile(ms, 50)), float(np.percentile(ms, 95))


def _service(model, *, prefetch: bool):
    from backend.service import DesignService, ServiceConfig, load_build_kit

    return DesignService(
        ServiceConfig(prefetch=prefetch), genome=model, genome_detail="bench", build_kit=load_build_kit()[0]
    )


def bench_api(model, a: np.ndarray, b: np.ndarray, ts: list[float], *, prefetch: bool) -> list[float]:
    import httpx2 as httpx
    import uvicorn

    from backend.api import create_app

    service = _service(model, prefetch=prefetch)
    server = uvicorn.Server(
        uvicorn.Config(create_app(service), host="127.0.0.1", port=0, log_level="warning")
    )
    th = threading.Thread(target=server.run, daemon=True)
    th.start()
    while not server.started:
        time.sleep(0.01)
    port = server.servers[0].sockets[0].getsockname()[1]
    if prefetch:  # what the studio does when the corners are set: the track, nearest first
        service.prefetch(np.stack([service.slerp(a, b, t) for t in ts]))
        service.prefetch_idle(None)
    out = []
    with httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=120) as c:
        for t in ts:
            t0 = time.perf_counter()
            z = c.post("/api/genomes/slerp", json={"a": a.tolist(), "b": b.tolist(), "t": t}).json()["z"]
            design = c.post("/api/genomes/decode", json={"z": z}).json()["design"]
            glb = c.post("/api/designs/mesh", json={"design": design})
            assert glb.status_code == 200 and glb.content[:4] == b"glTF"
            out.append(1000 * (time.perf_counter() - t0))
    server.should_exit = True
    th.join(5)
    service.close()
    return out


def bench_studio(model, a: np.ndarray, b: np.ndarray, ts: list[float], *, prefetch: bool):
    """A real tab (headless Chromium) is connected; the slider is moved through the
    session's own entry point and each step is timed until its body has been drawn."""
    import tempfile
    from dataclasses import replace

    from playwright.sync_api import sync_playwright

    from frontend.studio import Studio, StudioConfig

    studio = Studio(StudioConfig(port=0), service=_service(model, prefetch=prefetch))
    total, firsts, parts = [], [], []
    with sync_playwright() as pw, tempfile.TemporaryDirectory() as profile:
        ctx = pw.chromium.launch_persistent_context(
            profile, executable_path=CHROMIUM, args=CHROMIUM_ARGS, headless=True
        )
        page = ctx.new_page()
        page.goto(f"http://127.0.0.1:{studio.port}/")
        while not studio.sessions:
            time.sleep(0.01)
        s = next(iter(studio.sessions.values()))
        while s.updates < 1:
            time.sleep(0.01)
        with s.lock:
            c = s.explorer.state.corners.copy()
            c[0], c[1] = a, b
            s.explorer.state = replace(s.explorer.state, corners=c, t=ts[0])
        track_s = 0.0
        if prefetch:
            t0 = time.perf_counter()
            s.prefetch_track()
            studio.service.prefetch_idle(None)
            track_s = time.perf_counter() - t0
        for t in ts:
            n, p = s.updates, s.previews
            t0 = time.perf_counter()
            s.set_t(t)
            first = None
            while s.updates == n:
                if first is None and s.previews != p:
                    first = time.perf_counter()
                time.sleep(0.0005)
            done = time.perf_counter()
            total.append(1000 * (done - t0))
            firsts.append(1000 * ((first or done) - t0))
            parts.append(dict(s.last_timing_ms))
        ctx.close()
    studio.stop()
    studio.service.close()
    return total, firsts, parts, track_s


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--steps", type=int, default=25, help="slider positions per row")
    ap.add_argument("--model", default="shipped", help="shipped (default), tiny, or a checkpoint path")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    from backend.genome import random_genome

    model, what = _model(args.model)
    rng = np.random.default_rng(args.seed)
    a, b = random_genome(rng), random_genome(rng)
    # Distinct positions a slider drag passes through (0.01 apart, as the studio's slider).
    ts = [round(k / 100, 2) for k in np.linspace(2, 98, args.steps).round().astype(int)]
    print(
        f"studio benchmark: {len(ts)} slerp steps per row, model: {what}; "
        f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
        f"load average {os.getloadavg()[0]:.2f}"
    )
    print(f"{'path':<22} | {'strategy':<20} | {'p50 ms':>7} | {'p95 ms':>7} | notes")
    print("-" * 96)
    for prefetch in (False, True):
        strat = "prefetched track" if prefetch else "cold (no prefetch)"
        p50, p95 = _stats(bench_api(model, a, b, ts, prefetch=prefetch))
        note = "slerp + decode + mesh (GLB)"
        print(f"{'API client (HTTP)':<22} | {strat:<20} | {p50:7.0f} | {p95:7.0f} | {note}", flush=True)
        tot, firsts, parts, track_s = bench_studio(model, a, b, ts, prefetch=prefetch)
        f50, f95 = _stats(firsts)
        print(
            f"{'studio: first frame':<22} | {strat:<20} | {f50:7.0f} | {f95:7.0f} | the exact body, or a "
            "nearby decoded one shown while it decodes",
            flush=True,
        )
        p50, p95 = _stats(tot)
        split = {k: float(np.median([p[k] for p in parts])) for k in ("decode", "view", "draw")}
        print(
            f"{'studio: exact body':<22} | {strat:<20} | {p50:7.0f} | {p95:7.0f} | median decode "
            f"{split['decode']:.0f}, compile+mesh {split['view']:.0f}, draw {split['draw']:.0f}"
            + (f"; whole 101-step track ready in {track_s:.1f} s" if prefetch else ""),
            flush=True,
        )


if __name__ == "__main__":
    main()
