"""The HTTP API: a FastAPI adapter over the engine (:mod:`backend.service`), with its
typed messages (the studio parses pasted genomes with :class:`GenomeMsg` too)."""

from backend.api._app import ROUTERS as ROUTERS
from backend.api._app import create_app as create_app
from backend.api._guard import TOKEN_HEADER as TOKEN_HEADER
from backend.api._messages import MAX_REQUEST_BYTES as MAX_REQUEST_BYTES
from backend.api._messages import CompileRequest as CompileRequest
from backend.api._messages import CompileResponse as CompileResponse
from backend.api._messages import DecodeRequest as DecodeRequest
from backend.api._messages import DecodeResponse as DecodeResponse
from backend.api._messages import DesignRequest as DesignRequest
from backend.api._messages import EncodeRequest as EncodeRequest
from backend.api._messages import EncodeResponse as EncodeResponse
from backend.api._messages import ErrorResponse as ErrorResponse
from backend.api._messages import GalleryEntry as GalleryEntry
from backend.api._messages import GalleryResponse as GalleryResponse
from backend.api._messages import GenomeMsg as GenomeMsg
from backend.api._messages import GraphNode as GraphNode
from backend.api._messages import HealthResponse as HealthResponse
from backend.api._messages import KinematicGraphMsg as KinematicGraphMsg
from backend.api._messages import KitJobMsg as KitJobMsg
from backend.api._messages import KitRequest as KitRequest
from backend.api._messages import SlerpRequest as SlerpRequest
from backend.api._messages import SlerpResponse as SlerpResponse
from backend.api._messages import StageStatus as StageStatus
