"""Evolution: CMA-ES in the latent genome (the paper, Sect. 2.5) as persistent, resumable runs.

A run searches for designs that maximise a registered objective (a simulation task at a
tier, or a cheap geometric one), stores every evaluation, checkpoints after every ask and
tell, and resumes bit-identically. Baselines (raw-parameter CMA-ES, random genomes, the
paper's sampler, the no-contrastive genome) run under the same budget and seeds.
"""

from backend.evolution._config import GENOME_MODELS as GENOME_MODELS
from backend.evolution._config import METHODS as METHODS
from backend.evolution._config import PRESETS as PRESETS
from backend.evolution._config import ConfigError as ConfigError
from backend.evolution._config import RunConfig as RunConfig
from backend.evolution._fitness import STAGE_ORDER as STAGE_ORDER
from backend.evolution._fitness import STAGE_VALUES as STAGE_VALUES
from backend.evolution._fitness import Outcome as Outcome
from backend.evolution._fitness import graded_fitness as graded_fitness
from backend.evolution._objectives import Objective as Objective
from backend.evolution._objectives import ObjectiveError as ObjectiveError
from backend.evolution._objectives import get_objective as get_objective
from backend.evolution._objectives import list_objectives as list_objectives
from backend.evolution._objectives import objective_keys as objective_keys
from backend.evolution._objectives import register_objective as register_objective
from backend.evolution._run import EvolutionRun as EvolutionRun
from backend.evolution._run import resolve as resolve
from backend.evolution._store import Evaluation as Evaluation
from backend.evolution._store import EvaluationStore as EvaluationStore
from backend.evolution._store import GenerationStats as GenerationStats
