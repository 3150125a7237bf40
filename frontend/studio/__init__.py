"""The Viser design studio."""

from frontend.studio._app import Studio as Studio
from frontend.studio._app import StudioConfig as StudioConfig
from frontend.studio._barcode import barcode_figure as barcode_figure
from frontend.studio._barcode import barcode_rows as barcode_rows
from frontend.studio._body import BodyView as BodyView
from frontend.studio._colours import part_rgb as part_rgb
from frontend.studio._describe import design_parameters_md as design_parameters_md
from frontend.studio._describe import design_summary_md as design_summary_md
from frontend.studio._describe import walk_line_md as walk_line_md
from frontend.studio._explorer import Explorer as Explorer
from frontend.studio._explorer import WalkState as WalkState
from frontend.studio._explorer import axis_direction as axis_direction
from frontend.studio._explorer import nudge as nudge
from frontend.studio._explorer import snap as snap
from frontend.studio._kitview import KitView as KitView
from frontend.studio._kitview import pose_about_hinge as pose_about_hinge
from frontend.studio._kitview import sweep_profile as sweep_profile
from frontend.studio._overlays import graph_segments as graph_segments
from frontend.studio._overlays import grid_box_segments as grid_box_segments
from frontend.studio._overlays import surface_voxels as surface_voxels
from frontend.studio._pad import pad_figure as pad_figure
from frontend.studio._session import StudioSession as StudioSession
from frontend.studio._worker import LatestWorker as LatestWorker
