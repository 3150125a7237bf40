"""One browser tab of the studio: its panels, its scene, the body on show.

Panels (a tab group): **Explore** (where genomes come from, the slerp slider and the
2-D pad, nudges and history, the double barcode, the genome as copyable text),
**Inspect** (summary and validity, overlays, decoded parameters) and **Kit** (build
with progress, BOM, downloads). Bodies are computed by a :class:`LatestWorker`, kits by
their own thread, so the page stays responsive while either runs.
"""

from __future__ import annotations

import threading
import time
from typing import TYPE_CHECKING

import numpy as np
import viser

from backend.api import GenomeMsg
from backend.design import MAX_JSON_BYTES, Design, DesignError, sample_design
from backend.service import DesignService, DesignView, GenomeUnavailableError
from frontend.studio._barcode import barcode_figure
from frontend.studio._body import BodyView
from frontend.studio._describe import design_parameters_md, design_summary_md, walk_line_md
from frontend.studio._explorer import PAD_STEP, T_STEP, Explorer
from frontend.studio._kitview import KitView
from frontend.studio._overlays import draw_graph, draw_voxels
from frontend.studio._pad import pad_figure
from frontend.studio._worker import LatestWorker

if TYPE_CHECKING:
    from frontend.studio._app import Studio


class StudioSession:
    """One browser tab: its GUI, its scene and the design it shows."""

    def __init__(self, studio: Studio, client: viser.ClientHandle) -> None:
        self.studio = studio
        self.client = client
        self.service: DesignService = studio.service
        self.lock = threading.RLock()
        self.rng = np.random.default_rng(studio.config.seed + client.client_id)
        self.design: Design | None = None
        """The design on show."""
        self.view: DesignView | None = None
        """Report, graph and meshes of the design on show."""
        self.z: np.ndarray | None = None
        """The genome the body on show was decoded from (None for a design shown as is)."""
        self.source = ""
        """How the body on show came about, in words."""
        self.updates = 0
        """Exact bodies drawn so far (tests and the benchmark wait on it)."""
        self.previews = 0
        """Stand-in bodies drawn (a nearby decoded position while the exact one decodes)."""
        self.last_timing_ms: dict[str, float] = {}
        """Wall times (ms) of the last update: decode, view (compile + meshes), draw, total."""
        self.explorer: Explorer | None = None
        self.genome_note = self.service.genome_detail
        if self.service.genome is not None:
            try:
                self.explorer = Explorer(self.service, self.rng)
            except GenomeUnavailableError as exc:
                self.genome_note = str(exc)
        self.body = BodyView(client.scene)
        self._overlays: dict[str, list[viser.SceneNodeHandle]] = {}
        self.kit = KitView(self)
        self.worker = LatestWorker(f"studio-body-{client.client_id}", on_error=self._report_error)
        self._build_gui()
        client.camera.fov = float(np.deg2rad(45.0))
        client.camera.position = (0.62, -0.62, 0.48)  # the whole 0.64 m grid cube in view
        client.camera.look_at = (0.0, 0.0, 0.0)
        if self.explorer is not None:
            self.worker.submit(self.refresh_genome)
            self.prefetch_track()
        else:
            first = self.service.gallery()[0]
            self.worker.submit(lambda: self.show_design(first.design, source=f"Gallery design {first.id}"))

    # ----- GUI ------------------------------------------------------------------------------
    def _build_gui(self) -> None:
        gui = self.client.gui
        gui.add_markdown("**Morphostudio** · evolving freeform manipulators")
        tabs = gui.add_tab_group()
        with tabs.add_tab("Explore", viser.Icon.DNA):
            self._build_explore(gui)
        with tabs.add_tab("Inspect", viser.Icon.EYE):
            self._build_inspect(gui)
        with tabs.add_tab("Kit", viser.Icon.PACKAGE):
            self.kit.build_gui(gui)

    def _build_explore(self, gui: viser.GuiApi) -> None:
        has = self.explorer is not None
        self.genome_status = gui.add_markdown(
            self.genome_note
            if has
            else f"**No genome model.** {self.genome_note} "
            "The sampler, the gallery and design files still work."
        )
        with gui.add_folder("Start from"):
            self.random_button = gui.add_button(
                "Random genome", icon=viser.Icon.ARROWS_SHUFFLE, disabled=not has
            )
            self.random_button.on_click(self._on_random)
            self.sample_button = gui.add_button("Next sample", icon=viser.Icon.DICE)
            self.sample_button.on_click(self._on_sample)
            items = self.service.gallery()
            self._gallery_ids = {f"{g.id} · {tuple(g.design.topology)}": g for g in items}
            self.gallery_pick = gui.add_dropdown("Gallery", tuple(self._gallery_ids))
            self.gallery_button = gui.add_button("Open gallery design", icon=viser.Icon.PHOTO)
            self.gallery_button.on_click(self._on_gallery)
            self.upload = gui.add_upload_button("Open design file", icon=viser.Icon.UPLOAD, mime_type=".json")
            self.upload.on_upload(self._on_upload)
        self.walk_summary = gui.add_markdown("")
        with gui.add_folder("Walk the genome", visible=has):
            self.mode = gui.add_dropdown("Mode", ("slerp A→B", "pad A B C D"))
            self.mode.on_update(self._on_mode)
            self.t_slider = gui.add_slider("t (A→B)", min=0.0, max=1.0, step=T_STEP, initial_value=0.0)
            self.t_slider.on_update(self._on_t)
            self.u_slider = gui.add_slider(
                "pad u", min=0.0, max=1.0, step=PAD_STEP, initial_value=0.0, visible=False
            )
            self.v_slider = gui.add_slider(
                "pad v", min=0.0, max=1.0, step=PAD_STEP, initial_value=0.0, visible=False
            )
            self.u_slider.on_update(self._on_pad)
            self.v_slider.on_update(self._on_pad)
            # Viser 1.1.1 lays plots out at height = aspect × width (seen in screenshots;
            # its docstring says width/height), hence aspects below 1 for wide plots.
            self.pad_plot = gui.add_plotly(pad_figure(0.0, 0.0), aspect=0.6, visible=False)
            self.corner_buttons = gui.add_button_group("Set corner to current", ("A", "B", "C", "D"))
            self.corner_buttons.on_click(self._on_corner)
            self.reroll = gui.add_button_group("Randomise", ("B", "C and D", "all"))
            self.reroll.on_click(self._on_reroll)
        with gui.add_folder("Genome"):
            self.barcode_label = gui.add_markdown(
                "Double barcode of the genome on show: upper row the positive part of each of the "
                "32 dimensions, lower row the negative part; darker is larger.",
                visible=has,
            )
            self.barcode = gui.add_plotly(barcode_figure(np.zeros(32)), aspect=0.3, visible=has)
            self.genome_text = gui.add_text("Genome (JSON)", "", multiline=True)
            self.use_genome = gui.add_button("Use genome from text", disabled=not has)
            self.use_genome.on_click(self._on_use_genome)
        with gui.add_folder("Nudge", visible=has):
            self.nudge_dir = gui.add_dropdown("Direction", ("random", "one dimension"))
            self.nudge_dim = gui.add_number("Dimension", 0, min=0, max=31, step=1)
            self.nudge_angle = gui.add_slider("Step (rad)", min=-0.6, max=0.6, step=0.01, initial_value=0.15)
            self.nudge_button = gui.add_button("Nudge", icon=viser.Icon.ARROW_RIGHT)
            self.nudge_button.on_click(self._on_nudge)
            self.back_button = gui.add_button("Back", icon=viser.Icon.ARROW_BACK_UP, disabled=True)
            self.back_button.on_click(self._on_back)

    def _build_inspect(self, gui: viser.GuiApi) -> None:
        self.summary = gui.add_markdown("")
        self.timing = gui.add_markdown("")
        with gui.add_folder("Show"):
            self.show_voxels = gui.add_checkbox("Voxel grid", False)
            self.show_graph = gui.add_checkbox("Kinematic graph", False)
            self.opacity = gui.add_slider("Part opacity", min=0.1, max=1.0, step=0.05, initial_value=1.0)
            self.show_voxels.on_update(lambda _: self._submit_overlays())
            self.show_graph.on_update(lambda _: self._submit_overlays())
            self.opacity.on_update(lambda _: self.body.set_opacity(self.opacity.value))
            self.kit.build_show_gui(gui)
        with gui.add_folder("Decoded parameters", expand_by_default=False):
            self.params = gui.add_markdown("")

    # ----- callbacks (viser thread pool): record intent, let the worker draw ---------------
    def _ui(self, ev: viser.GuiEvent) -> bool:
        """True for events from the person (programmatic value syncs come with no client)."""
        return ev.client is not None

    def _on_random(self, _: viser.GuiEvent) -> None:
        with self.lock:
            self.explorer.start_from(self.service.random_genome(self.rng))
        self._after_step()

    def _on_sample(self, _: viser.GuiEvent) -> None:
        with self.lock:
            design = sample_design(self.rng)
        self.worker.submit(lambda: self.open_design(design, source="Sampled design (the paper's sampler)"))

    def _on_gallery(self, _: viser.GuiEvent) -> None:
        g = self._gallery_ids[self.gallery_pick.value]
        self.worker.submit(lambda: self.open_design(g.design, source=f"Gallery design {g.id}"))

    def _on_upload(self, _: viser.GuiEvent) -> None:
        f = self.upload.value
        if len(f.content) > MAX_JSON_BYTES:
            self._notify(
                "Design file too large", f"{f.name} is {len(f.content)} bytes, at most {MAX_JSON_BYTES}."
            )
            return
        try:
            design = Design.from_json(f.content)
        except DesignError as exc:
            self._notify("Not a valid design", f"{f.name}: {exc}")
            return
        self.worker.submit(lambda: self.open_design(design, source=f"Design file {f.name}"))

    def _on_mode(self, ev: viser.GuiEvent) -> None:
        pad = self.mode.value.startswith("pad")
        self.t_slider.visible = not pad
        self.u_slider.visible = self.v_slider.visible = self.pad_plot.visible = pad
        if self._ui(ev):
            with self.lock:
                if pad:
                    self.explorer.set_pad(self.u_slider.value, self.v_slider.value)
                else:
                    self.explorer.set_t(self.t_slider.value)
            self.worker.submit(self.refresh_genome)
            self.prefetch_track()

    def _on_t(self, ev: viser.GuiEvent) -> None:
        if self._ui(ev):
            self.set_t(self.t_slider.value)

    def _on_pad(self, ev: viser.GuiEvent) -> None:
        if self._ui(ev):
            self.set_pad(self.u_slider.value, self.v_slider.value)

    def _on_corner(self, _: viser.GuiEvent) -> None:
        with self.lock:
            if self.z is None:
                self._notify("No genome on show", "Open a design with a genome model loaded first.")
                return
            self.explorer.set_corner(self.corner_buttons.value, self.z)
        self._after_step()

    def _on_reroll(self, _: viser.GuiEvent) -> None:
        names = {"B": ("B",), "C and D": ("C", "D"), "all": ("A", "B", "C", "D")}[self.reroll.value]
        with self.lock:
            self.explorer.randomise(*names)
        self._after_step()

    def _on_nudge(self, _: viser.GuiEvent) -> None:
        dim = int(self.nudge_dim.value) if self.nudge_dir.value == "one dimension" else None
        with self.lock:
            try:
                self.explorer.nudge(float(self.nudge_angle.value), dim=dim)
            except ValueError as exc:
                self._notify("Cannot nudge", str(exc))
                return
        self._after_step()

    def _on_back(self, _: viser.GuiEvent) -> None:
        with self.lock:
            self.explorer.back()
        self._after_step()

    def _on_use_genome(self, _: viser.GuiEvent) -> None:
        try:
            z = np.asarray(GenomeMsg.model_validate_json(self.genome_text.value).z)
        except ValueError as exc:  # pydantic's ValidationError is a ValueError
            msg = "; ".join(e["msg"].removeprefix("Value error, ") for e in getattr(exc, "errors", list)())
            self._notify("Not a genome", msg or str(exc))
            return
        with self.lock:
            self.explorer.start_from(z)
        self._after_step()

    # ----- state changes (also the benchmark's and the tests' entry points) -----------------
    def set_t(self, t: float) -> None:
        """Move the slerp slider to ``t`` and redraw (asynchronously)."""
        with self.lock:
            self.explorer.set_t(t)
        self.worker.submit(self.refresh_genome)

    def set_pad(self, u: float, v: float) -> None:
        """Move the pad to ``(u, v)`` and redraw (asynchronously)."""
        with self.lock:
            self.explorer.set_pad(u, v)
        self.worker.submit(self.refresh_genome)

    def _after_step(self) -> None:
        self._sync_walk_gui()
        self.worker.submit(self.refresh_genome)
        self.prefetch_track()

    def prefetch_track(self) -> None:
        """Decode, in the background, every position the sliders can reach from here."""
        if self.explorer is not None:
            with self.lock:
                track = self.explorer.track()
            self.service.prefetch(track, owner=self)

    def _sync_walk_gui(self) -> None:
        s = self.explorer.state
        with self.client.atomic():
            self.mode.value = "pad A B C D" if s.mode == "pad" else "slerp A→B"
            self.t_slider.value = s.t
            self.u_slider.value = s.u
            self.v_slider.value = s.v
            self.back_button.disabled = not self.explorer.history
            self.back_button.label = f"Back ({len(self.explorer.history)})"

    def refresh_genome(self) -> None:
        """Decode the genome the walk is at and show its body (runs in the worker).

        If that position is not decoded yet but a nearby one is (the prefetcher works
        outward from where the slider was), that body is shown at once, marked as such,
        and replaced when the decode is done.
        """
        t0 = time.perf_counter()
        with self.lock:
            z = self.explorer.z
            where = self.explorer.where()
            mode = self.explorer.state.mode
            near = [] if self.service.cached_decode(z) is not None else self.explorer.neighbours()
        for words, zn in near:
            d = self.service.cached_decode(zn)
            if d is not None and d != self.design and self.service.cached_view(d) is not None:
                self._show(
                    d,
                    z=zn,
                    source=f"Nearest decoded position, {words} (decoding {where} …)",
                    t_decode=0.0,
                    final=False,
                )
                break
        design = self.service.decode(z)
        label = "slerp A→B at" if mode == "slerp" else "pad at"
        self._show(design, z=z, source=f"Decoded genome: {label} {where}", t_decode=time.perf_counter() - t0)

    def open_design(self, design: Design, *, source: str) -> None:
        """Show ``design`` as it is; with a model, its genome becomes corner A."""
        z = None
        if self.explorer is not None:
            z = self.service.encode(design)
            with self.lock:
                self.explorer.start_from(z)
            self._sync_walk_gui()
            self.prefetch_track()
            source += " (its genome is now corner A: move the slider to walk from it)"
        self._show(design, z=z, source=source, t_decode=0.0)

    def show_design(self, design: Design, *, source: str) -> None:
        """Show ``design`` as it is, with no genome."""
        self._show(design, z=None, source=source, t_decode=0.0)

    def _show(
        self, design: Design, *, z: np.ndarray | None, source: str, t_decode: float, final: bool = True
    ) -> None:
        """Draw ``design`` and describe it; ``final`` False marks a stand-in (a nearby
        position's body shown while the exact one decodes), counted in :attr:`previews`."""
        t1 = time.perf_counter()
        view = self.service.view(design)  # compile + meshes, or a cache hit
        t3 = time.perf_counter()
        with self.lock, self.client.atomic():
            self.design, self.view, self.z, self.source = design, view, z, source
            self.body.show(view.parts)
            self.summary.content = design_summary_md(view, source=source)
            self.walk_summary.content = walk_line_md(view)
            self.params.content = design_parameters_md(design)
            self.genome_text.value = GenomeMsg(z=z.tolist()).model_dump_json() if z is not None else ""
            if z is not None:
                self.barcode.figure = barcode_figure(z)
            if self.explorer is not None and self.explorer.state.mode == "pad":
                self.pad_plot.figure = pad_figure(self.explorer.state.u, self.explorer.state.v)
            self._draw_overlays()
            self.kit.design_changed(design)
        t4 = time.perf_counter()
        self.last_timing_ms = {
            "decode": 1000 * t_decode,
            "view": 1000 * (t3 - t1),
            "draw": 1000 * (t4 - t3),
            "total": 1000 * (t_decode + t4 - t1),
        }
        if not final:
            self.previews += 1
            return
        self.timing.content = (
            "*updated in {total:.0f} ms (decode {decode:.0f}, compile and mesh {view:.0f}, "
            "draw {draw:.0f})*".format(**self.last_timing_ms)
        )
        self.updates += 1

    def _submit_overlays(self) -> None:
        def job() -> None:
            with self.lock, self.client.atomic():
                self._draw_overlays()

        self.worker.submit(job)

    def _draw_overlays(self) -> None:
        """(Re)draw the toggled overlays of the body on show; remove the others."""
        view = self.view
        if view is None:
            return
        for h in self._overlays.pop("voxels", []) + self._overlays.pop("graph", []):
            h.remove()
        if self.show_voxels.value:
            self._overlays["voxels"] = draw_voxels(self.client.scene, self.service.compile(view.design))
        if self.show_graph.value:
            self._overlays["graph"] = draw_graph(self.client.scene, view.graph)

    # ----- messages ----------------------------------------------------------------------
    def _notify(self, title: str, body: str) -> None:
        self.client.add_notification(title, body, auto_close_seconds=8.0, color="red")

    def _report_error(self, exc: BaseException) -> None:
        self._notify(type(exc).__name__, str(exc) or repr(exc))

    def close(self, *, wait: bool = False) -> None:
        """Stop this tab's worker and animation (``wait``: also a kit build in flight)."""
        self.worker.close()
        self.service.cancel_prefetch(owner=self)
        self.kit.close(wait=wait)
