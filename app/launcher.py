"""Wires the studio together: the HTTP API in a background thread and the Viser studio,
over one shared :class:`~backend.service.DesignService` (one model, one cache).

Both bind to loopback unless told otherwise; any other interface needs an access token
(``--token`` or ``$MORPHO_TOKEN``), which every API call and every studio tab must then
present.
"""

from __future__ import annotations

import ipaddress
import threading
import time
from dataclasses import dataclass
from typing import Any

TOKEN_ENV = "MORPHO_TOKEN"
"""Environment variable read when ``--token`` is not given."""
API_START_TIMEOUT_S = 20.0
"""How long the API server may take to bind before the launch is called off."""


class LaunchError(ValueError):
    """A launch configuration that must not or cannot be served; the message names the flag."""


def is_loopback(host: str) -> bool:
    """True for ``localhost`` and loopback addresses (127.0.0.0/8, ::1)."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


@dataclass(frozen=True)
class LaunchConfig:
    """Everything ``morpho studio`` decides before serving."""

    host: str = "127.0.0.1"
    """Interface for both servers."""
    port: int = 8080
    """Studio (Viser) port."""
    api_port: int = 8000
    """HTTP API port (OpenAPI docs at ``/docs``)."""
    token: str | None = None
    """Access token; required when ``host`` is not loopback."""
    model: str | None = None
    """Genome checkpoint; None uses the shipped one in ``models/``."""
    seed: int = 0
    """Seed of the studio's random genomes and samples."""
    jobs: str | None = None
    """The job store; None: :func:`backend.jobs.default_store_path`."""
    worker: bool = True
    """Run queued jobs (kit builds, …) in this process; off: ``morpho worker`` runs them."""


def check_launch(config: LaunchConfig) -> None:
    """Raise :class:`LaunchError` naming the problem if ``config`` must not be served."""
    if not is_loopback(config.host) and not config.token:
        raise LaunchError(
            f"--host {config.host} exposes the studio beyond this machine: give --token "
            f"(or set ${TOKEN_ENV}) so that only people with the token can use it"
        )
    for name in ("port", "api_port"):
        v = getattr(config, name)
        if not 1 <= v <= 65535:
            raise LaunchError(f"--{name.replace('_', '-')} must be in [1, 65535], got {v}")
    if config.port == config.api_port:
        raise LaunchError(f"--port and --api-port must differ, both are {config.port}")


class Running:
    """A launched studio: the API server (thread) and the Viser studio."""

    def __init__(
        self, studio: Any, api_server: Any, api_thread: threading.Thread, config: LaunchConfig
    ) -> None:
        self.studio = studio
        self.api_server = api_server
        self.api_thread = api_thread
        self.config = config

    @property
    def studio_url(self) -> str:
        return f"http://{_shown(self.config.host)}:{self.studio.port}/"

    @property
    def api_url(self) -> str:
        return f"http://{_shown(self.config.host)}:{self.config.api_port}"

    def stop(self) -> None:
        """Stop both servers (the API finishes the requests in flight), the prefetcher and
        the in-process worker (a running job goes back to the queue)."""
        self.api_server.should_exit = True
        self.studio.stop()
        self.api_thread.join(timeout=10.0)
        self.studio.service.close()


def _shown(host: str) -> str:
    return "127.0.0.1" if host in ("0.0.0.0", "::") else host


def launch(config: LaunchConfig, *, service: Any = None) -> Running:
    """Start the API thread and the studio; raise :class:`LaunchError` if either cannot."""
    import uvicorn

    from backend.api import create_app
    from backend.service import DesignService
    from frontend.studio import Studio, StudioConfig

    check_launch(config)
    service = service or DesignService.default(
        model_path=config.model, jobs_path=config.jobs, worker=config.worker
    )
    app = create_app(service, token=config.token)
    api = uvicorn.Server(
        uvicorn.Config(app, host=config.host, port=config.api_port, log_level="warning", lifespan="off")
    )
    failure: list[BaseException] = []

    def run_api() -> None:
        try:
            api.run()
        except BaseException as exc:  # uvicorn exits with SystemExit when it cannot bind
            failure.append(exc)

    thread = threading.Thread(target=run_api, name="morpho-api", daemon=True)
    thread.start()
    end = time.monotonic() + API_START_TIMEOUT_S
    while not api.started and thread.is_alive() and time.monotonic() < end:
        time.sleep(0.02)
    if not api.started:
        api.should_exit = True
        raise LaunchError(
            f"the API could not listen on {config.host}:{config.api_port} (is the port in use? "
            "choose another with --api-port)"
        )
    try:
        studio = Studio(
            StudioConfig(host=config.host, port=config.port, token=config.token, seed=config.seed),
            service=service,
        )
    except OSError as exc:
        api.should_exit = True
        raise LaunchError(f"the studio could not listen on {config.host}:{config.port}: {exc}") from None
    return Running(studio, api, thread, config)


def serve(config: LaunchConfig) -> None:
    """Start the studio and its API, print where they are, and block until Ctrl-C."""
    running = launch(config)
    s = running.studio
    moved = "" if s.port == config.port else f" (port {config.port} was busy)"
    print(f"Morphostudio is running. Open the studio: {running.studio_url}{moved}", flush=True)
    print(f"HTTP API: {running.api_url}/api/health · OpenAPI docs: {running.api_url}/docs", flush=True)
    print(s.service.genome_detail, flush=True)
    print(s.service.fabrication_detail, flush=True)
    if config.token:
        print("Access token required: the studio asks for it; API calls send it as X-Morpho-Token.")
    try:
        while running.api_thread.is_alive():
            time.sleep(0.5)
    finally:
        running.stop()
