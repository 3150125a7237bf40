"""The latent genome: design tokens, grammar, geometric masking, encoder/decoder model."""

from backend.genome._tokens import ACTIVATION_POSITIONS as ACTIVATION_POSITIONS
from backend.genome._tokens import BOS as BOS
from backend.genome._tokens import EOS as EOS
from backend.genome._tokens import EXTEND as EXTEND
from backend.genome._tokens import MAX_BINS as MAX_BINS
from backend.genome._tokens import MAX_LEN as MAX_LEN
from backend.genome._tokens import NEW_APPENDAGE as NEW_APPENDAGE
from backend.genome._tokens import PAD as PAD
from backend.genome._tokens import POSITION_BINS as POSITION_BINS
from backend.genome._tokens import POSITION_IS_CONTROL as POSITION_IS_CONTROL
from backend.genome._tokens import POSITION_PARAM_INDEX as POSITION_PARAM_INDEX
from backend.genome._tokens import POSITION_SPECS as POSITION_SPECS
from backend.genome._tokens import SEGMENT_STRIDE as SEGMENT_STRIDE
from backend.genome._tokens import SEGMENTS_START as SEGMENTS_START
from backend.genome._tokens import VALUE_OFFSET as VALUE_OFFSET
from backend.genome._tokens import VOCAB_SIZE as VOCAB_SIZE
from backend.genome._tokens import TokenError as TokenError
from backend.genome._tokens import design_to_tokens as design_to_tokens
from backend.genome._tokens import designs_to_tokens as designs_to_tokens
from backend.genome._tokens import pad_batch as pad_batch
from backend.genome._tokens import tokens_to_design as tokens_to_design
