"""The Viser design studio."""

from frontend.studio._app import Studio as Studio
from frontend.studio._app import StudioConfig as StudioConfig
from frontend.studio._app import StudioSession as StudioSession
from frontend.studio._app import design_summary_md as design_summary_md
from frontend.studio._body import BodyView as BodyView
from frontend.studio._colours import part_rgb as part_rgb
