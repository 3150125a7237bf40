"""The HTTP API and the service behind it (shared with the Viser studio)."""

from backend.api._service import DesignService as DesignService
from backend.api._service import ServiceConfig as ServiceConfig
from backend.api._service import ViewPart as ViewPart
