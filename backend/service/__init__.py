"""The engine: one object (:class:`DesignService`) that decodes, compiles, meshes and
builds kits, memoised, for the HTTP API and the Viser studio alike."""

from backend.service._gallery import GalleryItem as GalleryItem
from backend.service._gallery import load_gallery as load_gallery
from backend.service._kits import KIT_BUILD as KIT_BUILD
from backend.service._kits import KIT_ZIP as KIT_ZIP
from backend.service._kits import job_reasons as job_reasons
from backend.service._kits import job_rejected as job_rejected
from backend.service._lru import LRU as LRU
from backend.service._prefetch import Prefetcher as Prefetcher
from backend.service._service import DesignService as DesignService
from backend.service._service import Genome as Genome
from backend.service._service import ServiceConfig as ServiceConfig
from backend.service._service import unit_genome as unit_genome
from backend.service._stages import FabricationUnavailableError as FabricationUnavailableError
from backend.service._stages import GenomeModelLike as GenomeModelLike
from backend.service._stages import GenomeUnavailableError as GenomeUnavailableError
from backend.service._stages import KitBuilder as KitBuilder
from backend.service._stages import Progress as Progress
from backend.service._stages import load_build_kit as load_build_kit
from backend.service._stages import load_genome_model as load_genome_model
from backend.service._views import DesignView as DesignView
from backend.service._views import ViewPart as ViewPart
from backend.service._views import view_glb as view_glb
