"""The Viser studio: one :class:`Studio` server, one :class:`StudioSession` per browser tab.

Every tab gets its own GUI and scene (``client.gui`` / ``client.scene``); nothing about a
design lives in the shared scene, so two people exploring at once do not move each
other's sliders, and a tab that has not given the access token sees no design at all.
"""

from __future__ import annotations

import hmac
import threading
from dataclasses import dataclass

import viser

from backend.service import DesignService
from frontend.studio._session import StudioSession


@dataclass(frozen=True)
class StudioConfig:
    """Where and how the studio serves."""

    host: str = "127.0.0.1"
    """Interface to bind (loopback by default; anything else needs ``token``)."""
    port: int = 8080
    """Port of the studio page and its websocket (0: any free port)."""
    token: str | None = None
    """Access token a tab must enter before it gets a session (None: no gate)."""
    seed: int = 0
    """Seed of each tab's random genomes and samples (tab ``i`` uses ``seed + i``)."""


class Studio:
    """The Viser server and its sessions (one per connected, admitted tab)."""

    def __init__(self, config: StudioConfig | None = None, *, service: DesignService | None = None) -> None:
        self.config = config or StudioConfig()
        self._own_service = service is None
        self.service = service or DesignService()
        self.sessions: dict[int, StudioSession] = {}
        self._lock = threading.Lock()
        self._gates: dict[int, list[viser.GuiInputHandle]] = {}
        self.server = viser.ViserServer(
            host=self.config.host, port=self.config.port, label="Morphostudio", verbose=False
        )
        self.server.gui.configure_theme(control_width="large", show_share_button=False, show_logo=False)
        self.server.scene.set_up_direction("+z")
        self.server.scene.add_grid(
            "/floor", width=0.64, height=0.64, cell_size=0.04, position=(0.0, 0.0, -0.32)
        )
        self.server.on_client_connect(self._connect)
        self.server.on_client_disconnect(self._disconnect)

    @property
    def port(self) -> int:
        """The port actually bound (Viser moves up when the asked one is busy)."""
        return self.server.get_port()

    def _connect(self, client: viser.ClientHandle) -> None:
        if self.config.token is None:
            self._admit(client)
            return
        # The page is public; the studio is not. Until the tab gives the token it has
        # only this form, and the shared scene holds nothing but the floor grid.
        note = client.gui.add_markdown("**Morphostudio** · this studio needs its access token.")
        field = client.gui.add_text("Access token", "")
        enter = client.gui.add_button("Enter")

        def check(_: viser.GuiEvent) -> None:
            if hmac.compare_digest(field.value.encode(), self.config.token.encode()):
                for h in self._gates.pop(client.client_id, []):
                    h.remove()
                self._admit(client)
            else:
                client.add_notification(
                    "Wrong token", "Ask whoever started the studio.", color="red", auto_close_seconds=5.0
                )

        enter.on_click(check)
        self._gates[client.client_id] = [note, field, enter]

    def _admit(self, client: viser.ClientHandle) -> None:
        session = StudioSession(self, client)
        with self._lock:
            self.sessions[client.client_id] = session

    def _disconnect(self, client: viser.ClientHandle) -> None:
        self._gates.pop(client.client_id, None)
        with self._lock:
            session = self.sessions.pop(client.client_id, None)
        if session is not None:
            session.close()

    def stop(self) -> None:
        """Close the server and every connection; wait for kit builds in flight (and stop
        the service's prefetcher if the studio made the service)."""
        self.server.stop()
        for s in list(self.sessions.values()):
            s.close(wait=True)
        if self._own_service:
            self.service.close()
