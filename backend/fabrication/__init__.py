"""Fabrication: from a design to a print-ready, assembly-ready robot kit.

design → compiler parts → servo per joint, placed by measured fit → print lattices split at
the knuckles → material sweep → meshes carved for servos, frames, screws, inserts and cable
channels → the assembly checked as manifold solids (rest overlaps, screw access, insert walls,
cable paths, joint limits with the distal chains carried along) → parts laid flat for the bed →
masses, STL (mm), URDF/MJCF (m), BOM. Rejections are :class:`backend.compiler.Reason`.
Every hardware number lives in
:mod:`backend.fabrication._hardware`; ``docs/fabrication.md`` states the choices.
"""

from backend.fabrication._assembly import JointLimits as JointLimits
from backend.fabrication._bom import BOM_COLUMNS as BOM_COLUMNS
from backend.fabrication._bom import PRICES_USD as PRICES_USD
from backend.fabrication._bom import Bom as Bom
from backend.fabrication._bom import BomRow as BomRow
from backend.fabrication._bom import bill_of_materials as bill_of_materials
from backend.fabrication._cable import CableRoute as CableRoute
from backend.fabrication._hardware import Box as Box
from backend.fabrication._hardware import printed_mass_kg as printed_mass_kg
from backend.fabrication._kit import KIT_FORMAT as KIT_FORMAT
from backend.fabrication._kit import PRESETS as PRESETS
from backend.fabrication._kit import STAGES as STAGES
from backend.fabrication._kit import CheckResult as CheckResult
from backend.fabrication._kit import Kit as Kit
from backend.fabrication._kit import KitConfig as KitConfig
from backend.fabrication._kit import KitJoint as KitJoint
from backend.fabrication._kit import PartResult as PartResult
from backend.fabrication._kit import build_kit as build_kit
from backend.fabrication._mass import MassProperties as MassProperties
from backend.fabrication._mount import FitConfig as FitConfig
from backend.fabrication._mount import JointMount as JointMount
from backend.fabrication._mount import plan_mounts as plan_mounts
from backend.fabrication._print import PrintConfig as PrintConfig
from backend.fabrication._print import PrintLayout as PrintLayout
from backend.fabrication._solid import PartField as PartField
from backend.fabrication._solid import build_fields as build_fields
from backend.fabrication._sweep import JointSweep as JointSweep
from backend.fabrication._sweep import SweepConfig as SweepConfig
from backend.fabrication._sweep import rotation as rotation
from backend.fabrication._sweep import sweep_joint as sweep_joint
