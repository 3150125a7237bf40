"""The design space: parameter table, typed design model, rules, JSON and the sampler."""

from backend.design._design import DESIGN_FORMAT as DESIGN_FORMAT
from backend.design._design import MAX_JSON_BYTES as MAX_JSON_BYTES
from backend.design._design import Design as Design
from backend.design._design import DesignError as DesignError
from backend.design._design import Hub as Hub
from backend.design._design import Segment as Segment
from backend.design._design import Spoke as Spoke
from backend.design._sampler import APPENDAGE_COUNT_RATIO as APPENDAGE_COUNT_RATIO
from backend.design._sampler import SampleStats as SampleStats
from backend.design._sampler import sample_design as sample_design
from backend.design._sampler import sample_designs as sample_designs
from backend.design._sampler import sample_segment_counts as sample_segment_counts
from backend.design._space import HINGE_AXES as HINGE_AXES
from backend.design._space import HUB_PARAMS as HUB_PARAMS
from backend.design._space import MAX_APPENDAGES as MAX_APPENDAGES
from backend.design._space import MAX_SEGMENTS as MAX_SEGMENTS
from backend.design._space import N_ROOT_PARAMS as N_ROOT_PARAMS
from backend.design._space import N_SEGMENT_PARAMS as N_SEGMENT_PARAMS
from backend.design._space import N_SPOKES as N_SPOKES
from backend.design._space import SEGMENT_PARAMS as SEGMENT_PARAMS
from backend.design._space import SPOKE_FOOT_TO_TIP_M as SPOKE_FOOT_TO_TIP_M
from backend.design._space import SPOKE_PARAMS as SPOKE_PARAMS
from backend.design._space import ParamSpec as ParamSpec
from backend.design._space import root_param_specs as root_param_specs
from backend.design._space import spec_table as spec_table
