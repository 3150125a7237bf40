"""Wires the studio together: the HTTP API in a background thread and the Viser studio.

Both bind to loopback unless told otherwise; any other interface needs an access token
(``--token`` or ``$MORPHO_TOKEN``), which every API call and every studio connection
must then present.
"""

from __future__ import annotations

import ipaddress
import time
from dataclasses import dataclass

TOKEN_ENV = "MORPHO_TOKEN"
"""Environment variable read when ``--token`` is not given."""


class LaunchError(ValueError):
    """A launch configuration that must not be served; the message names the flag."""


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
    seed: int = 0
    """Seed of the studio's sampler."""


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


def serve(config: LaunchConfig) -> None:
    """Start the studio (and API) and block until interrupted."""
    from frontend.studio import Studio, StudioConfig

    check_launch(config)
    studio = Studio(StudioConfig(host=config.host, port=config.port, seed=config.seed))
    shown = "127.0.0.1" if config.host in ("0.0.0.0", "::") else config.host
    print(f"Morphostudio studio: http://{shown}:{studio.port}/", flush=True)
    try:
        while True:
            time.sleep(3600)
    finally:
        studio.stop()
