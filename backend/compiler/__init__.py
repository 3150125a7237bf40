"""The compiler: design → skeleton → blended solids → voxel grid, kinematic graph, meshes."""

from backend.compiler._compile import ALL_CODES as ALL_CODES
from backend.compiler._compile import GEOMETRIC_CODES as GEOMETRIC_CODES
from backend.compiler._compile import CompiledDesign as CompiledDesign
from backend.compiler._compile import compile_design as compile_design
from backend.compiler._graph import KinematicGraph as KinematicGraph
from backend.compiler._graph import build_graph as build_graph
from backend.compiler._grid import DEFAULT_RESOLUTION as DEFAULT_RESOLUTION
from backend.compiler._grid import GRID_SIDE_M as GRID_SIDE_M
from backend.compiler._grid import GridSpec as GridSpec
from backend.compiler._mesh import DEFAULT_MESH_PITCH_M as DEFAULT_MESH_PITCH_M
from backend.compiler._mesh import part_mesh as part_mesh
from backend.compiler._mesh import part_meshes as part_meshes
from backend.compiler._parts import Part as Part
from backend.compiler._parts import build_parts as build_parts
from backend.compiler._report import CompileReport as CompileReport
from backend.compiler._report import Reason as Reason
from backend.compiler._resolutions import FIT_RESOLUTION as FIT_RESOLUTION
from backend.compiler._resolutions import MIN_API_RESOLUTION as MIN_API_RESOLUTION
from backend.compiler._resolutions import STUDIO_RESOLUTION as STUDIO_RESOLUTION
from backend.compiler._resolutions import VALIDITY_RESOLUTION as VALIDITY_RESOLUTION
from backend.compiler._skeleton import SegmentFrame as SegmentFrame
from backend.compiler._skeleton import Skeleton as Skeleton
from backend.compiler._skeleton import SpokeFrame as SpokeFrame
from backend.compiler._skeleton import build_skeleton as build_skeleton
from backend.compiler._skeleton import spoke_direction as spoke_direction
