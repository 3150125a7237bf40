"""The HTTP API and the service behind it (shared with the Viser studio)."""

from backend.api._gallery import GalleryItem as GalleryItem
from backend.api._gallery import load_gallery as load_gallery
from backend.api._messages import LATENT_DIM as LATENT_DIM
from backend.api._messages import MAX_REQUEST_BYTES as MAX_REQUEST_BYTES
from backend.api._messages import check_genome as check_genome
from backend.api._service import DesignService as DesignService
from backend.api._service import DesignView as DesignView
from backend.api._service import FabricationUnavailableError as FabricationUnavailableError
from backend.api._service import GenomeModelLike as GenomeModelLike
from backend.api._service import GenomeUnavailableError as GenomeUnavailableError
from backend.api._service import ServiceConfig as ServiceConfig
from backend.api._service import ViewPart as ViewPart
from backend.api._service import load_build_kit as load_build_kit
from backend.api._service import load_genome_model as load_genome_model
from backend.api._service import unit_genome as unit_genome
