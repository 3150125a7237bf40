"""The Viser studio: one :class:`Studio` server, one :class:`StudioSession` per browser tab.

Every tab gets its own GUI and scene (``client.gui`` / ``client.scene``), so two people
exploring at once do not move each other's sliders. Viser runs callbacks in a thread
pool; a session serialises its own updates with a lock.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np
import viser

from backend.api import DesignService
from backend.compiler import CompiledDesign
from backend.design import Design, sample_design
from frontend.studio._body import BodyView


@dataclass(frozen=True)
class StudioConfig:
    """Where and how the studio serves."""

    host: str = "127.0.0.1"
    """Interface to bind (loopback by default; anything else needs ``token``)."""
    port: int = 8080
    """Port of the studio page and its websocket."""
    seed: int = 0
    """Seed of the sampler behind "Next sample" (tab ``i`` uses ``seed + i``)."""


def design_summary_md(cd: CompiledDesign) -> str:
    """Markdown of a compiled design: topology, joints, validity and every reason."""
    d = cd.design
    r = cd.report()
    size_cm = ", ".join(f"{100 * s:.1f}" for s in r["size_m"])
    lines = [
        f"**Topology** `{tuple(d.topology)}` · **appendages** {d.n_appendages} · **joints** {d.n_joints}",
        "",
        f"**Volume** {1e6 * r['volume_m3']:.0f} cm³ · **appendage length** "
        f"{100 * r['appendage_length_m']:.1f} cm · **size** {size_cm} cm",
        "",
    ]
    if cd.valid:
        lines.append("**Valid**: yes, the body fits the grid and nothing intersects.")
    else:
        lines.append(f"**Valid**: no ({len(cd.reasons)} reason{'s' if len(cd.reasons) > 1 else ''})")
        lines += [f"- `{x.code}`: {x.message}" for x in cd.reasons]
    return "\n".join(lines)


class StudioSession:
    """One browser tab: its GUI, its scene and the design it shows."""

    def __init__(self, studio: Studio, client: viser.ClientHandle) -> None:
        self.studio = studio
        self.client = client
        self.lock = threading.RLock()
        self.rng = np.random.default_rng(studio.config.seed + client.client_id)
        self.design: Design | None = None
        """The design on show."""
        self.body = BodyView(client.scene)
        self._build_gui()
        client.camera.position = (0.42, -0.42, 0.34)
        client.camera.look_at = (0.0, 0.0, 0.0)
        self.next_sample()

    def _build_gui(self) -> None:
        gui = self.client.gui
        gui.add_markdown("## Morphostudio")
        self.next_button = gui.add_button("Next sample", icon=viser.Icon.DICE)
        self.next_button.on_click(lambda _: self.next_sample())
        self.summary = gui.add_markdown("")

    def next_sample(self) -> None:
        """Show a fresh design drawn by the paper's sampler."""
        with self.lock:
            self.show(sample_design(self.rng))

    def show(self, design: Design) -> None:
        """Compile, mesh and draw ``design``, and describe it in the panel."""
        with self.lock:
            service = self.studio.service
            cd = service.compile(design)
            parts = service.view_parts(design)
            with self.client.atomic():
                self.body.show(parts)
                self.summary.content = design_summary_md(cd)
            self.design = design


class Studio:
    """The Viser server and its sessions (one per connected tab)."""

    def __init__(self, config: StudioConfig | None = None, *, service: DesignService | None = None) -> None:
        self.config = config or StudioConfig()
        self.service = service or DesignService()
        self.sessions: dict[int, StudioSession] = {}
        self._lock = threading.Lock()
        self.server = viser.ViserServer(
            host=self.config.host, port=self.config.port, label="Morphostudio", verbose=False
        )
        self.server.gui.configure_theme(control_width="large", show_share_button=False)
        self.server.scene.set_up_direction("+z")
        self.server.scene.add_grid("/floor", width=0.64, height=0.64, cell_size=0.04, position=(0, 0, -0.32))
        self.server.on_client_connect(self._connect)
        self.server.on_client_disconnect(self._disconnect)

    @property
    def port(self) -> int:
        """The port actually bound (Viser moves up when the asked one is busy)."""
        return self.server.get_port()

    def _connect(self, client: viser.ClientHandle) -> None:
        session = StudioSession(self, client)
        with self._lock:
            self.sessions[client.client_id] = session

    def _disconnect(self, client: viser.ClientHandle) -> None:
        with self._lock:
            self.sessions.pop(client.client_id, None)

    def stop(self) -> None:
        """Close the server and every connection."""
        self.server.stop()
