"""The Kit tab: build the fabrication kit of the body on show (in a thread, with
progress), its BOM, and the downloads (kit zip, design JSON, genome JSON)."""

from __future__ import annotations

import threading
from typing import TYPE_CHECKING, Any

import viser

from backend.api import FabricationUnavailableError
from backend.api._messages import GenomeMsg
from backend.design import Design

if TYPE_CHECKING:
    from frontend.studio._session import StudioSession


class KitView:
    """Kit building and downloads for one session."""

    def __init__(self, session: StudioSession) -> None:
        self.session = session
        self.kit: Any | None = None
        """The kit of the design on show, once built."""
        self._build_thread: threading.Thread | None = None
        self._building: Design | None = None
        self.builds = 0
        """Kits finished in this session (tests wait on it)."""

    # ----- GUI ----------------------------------------------------------------------------
    def build_gui(self, gui: viser.GuiApi) -> None:
        service = self.session.service
        has = service.build_kit_fn is not None
        self.status = gui.add_markdown(
            "Build the kit to see the servos, cavities, joint limits and BOM."
            if has
            else f"**No fabrication stage.** {service.fabrication_detail}"
        )
        self.build_button = gui.add_button("Build kit", icon=viser.Icon.TOOL, disabled=not has)
        self.build_button.on_click(lambda _: self.start_build())
        self.progress = gui.add_progress_bar(0.0, visible=False)
        self.download_kit = gui.add_button("Download kit (.zip)", icon=viser.Icon.DOWNLOAD, disabled=not has)
        self.download_kit.on_click(self._on_download_kit)
        self.download_design = gui.add_button("Download design (.json)", icon=viser.Icon.FILE_DOWNLOAD)
        self.download_design.on_click(self._on_download_design)
        self.download_genome = gui.add_button("Download genome (.json)", icon=viser.Icon.FILE_DOWNLOAD)
        self.download_genome.on_click(self._on_download_genome)
        self.bom = gui.add_markdown("")

    def build_show_gui(self, gui: viser.GuiApi) -> None:
        """Inspector toggles that need the kit (none until the fabrication stage lands)."""

    # ----- state --------------------------------------------------------------------------
    def design_changed(self, design: Design) -> None:
        """The body on show changed: show its kit if one is built, else clear."""
        cached = None
        if self.session.service.build_kit_fn is not None:
            cached = self.session.service.cached_kit(design)
        self._show_kit(cached)

    def _show_kit(self, kit: Any | None) -> None:
        self.kit = kit
        if kit is None:
            self.bom.content = ""
            if self._building is None and self.session.service.build_kit_fn is not None:
                self.status.content = "Build the kit to see the servos, cavities, joint limits and BOM."
            return
        if kit.rejected:
            reasons = "\n".join(f"- {_reason(r)}" for r in kit.reasons)
            self.status.content = f"**This design cannot be built.**\n\n{reasons}"
        else:
            self.status.content = "**Kit ready.** It holds the STL parts, URDF, MJCF, BOM and assembly notes."
        # The fabrication stage's own table (the kit's bom.md), so studio and kit agree.
        self.bom.content = kit.bom.to_markdown()

    def start_build(self, *, then: Any = None) -> bool:
        """Build the kit of the design on show in a thread; False if one is running."""
        design = self.session.design
        if design is None or self._build_thread is not None:
            return False
        self._building = design
        self.progress.value = 0.0
        self.progress.visible = True
        self.build_button.disabled = True
        self.status.content = "Building the kit…"
        self._build_thread = threading.Thread(
            target=self._build, args=(design, then), name="studio-kit", daemon=True
        )
        self._build_thread.start()
        return True

    def _build(self, design: Design, then: Any) -> None:
        def progress(stage: str, fraction: float) -> None:
            self.progress.value = round(100.0 * max(0.0, min(1.0, fraction)), 1)
            self.status.content = f"Building the kit: {stage} ({100 * fraction:.0f} %)"

        try:
            kit = self.session.service.kit(design, progress=progress)
        except FabricationUnavailableError as exc:
            kit = None
            self.status.content = f"**No fabrication stage.** {exc}"
        except Exception as exc:  # shown to the person; the studio lives on
            kit = None
            self.status.content = f"**The kit build failed:** {type(exc).__name__}: {exc}"
        finally:
            self._build_thread = None
            self._building = None
            self.progress.visible = False
            self.build_button.disabled = False
        if kit is None:
            return
        self.builds += 1
        if self.session.design == design:
            with self.session.lock, self.session.client.atomic():
                self._show_kit(kit)
        if then is not None:
            then(kit)

    # ----- downloads -------------------------------------------------------------------------
    def _on_download_kit(self, ev: viser.GuiEvent) -> None:
        client = ev.client or self.session.client
        design = self.session.design
        kit = self.session.service.cached_kit(design) if design is not None else None

        def send(k: Any) -> None:
            if k.rejected:
                client.add_notification(
                    "No kit for this design",
                    "; ".join(_reason(r) for r in k.reasons),
                    color="red",
                    auto_close_seconds=8.0,
                )
                return
            client.send_file_download("kit.zip", k.to_zip_bytes(), save_immediately=True)

        if kit is not None:
            send(kit)
        elif not self.start_build(then=send):
            client.add_notification(
                "A kit is being built", "The download starts when it is done.", auto_close_seconds=4.0
            )

    def _on_download_design(self, ev: viser.GuiEvent) -> None:
        design = self.session.design
        if design is not None:
            (ev.client or self.session.client).send_file_download(
                "design.json", (design.to_json(indent=2) + "\n").encode(), save_immediately=True
            )

    def _on_download_genome(self, ev: viser.GuiEvent) -> None:
        client = ev.client or self.session.client
        z = self.session.z
        if z is None:
            client.add_notification(
                "No genome", "The body on show was not decoded from a genome.", auto_close_seconds=5.0
            )
            return
        client.send_file_download(
            "genome.json", GenomeMsg(z=z.tolist()).model_dump_json().encode(), save_immediately=True
        )

    def close(self) -> None:
        """Nothing to stop: a running build finishes into the shared cache."""


def _reason(r: Any) -> str:
    msg = getattr(r, "message", None)
    if msg is None and isinstance(r, dict):
        msg = r.get("message")
    return str(msg or r)
