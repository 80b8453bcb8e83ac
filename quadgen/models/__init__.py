"""Motion generator networks of the paper (PAE, CMoE decoder, sampler, phase predictor)."""

from quadgen.models.cmoe import CMoE, CMoEConfig, CMoEDecoder, CMoEOutput
from quadgen.models.pae import PAE, PAEConfig, PAEOutput, PeriodicAutoencoder, PhaseManifold, phase_vector
from quadgen.models.phase_predictor import PhasePrediction, PhasePredictor, PhasePredictorConfig
from quadgen.models.registry import build_model, checkpoint, from_checkpoint, model_config, register_model
from quadgen.models.sampler import InBetweenSampler, Sampler, SamplerConfig, SamplerRollout
from quadgen.models.state import STATE_DIM, VELOCITY_DIM, StateNormalizer, pack_state, unpack_state

__all__ = [
    "CMoE", "CMoEConfig", "CMoEDecoder", "CMoEOutput",
    "PAE", "PAEConfig", "PAEOutput", "PeriodicAutoencoder", "PhaseManifold", "phase_vector",
    "PhasePrediction", "PhasePredictor", "PhasePredictorConfig",
    "build_model", "checkpoint", "from_checkpoint", "model_config", "register_model",
    "InBetweenSampler", "Sampler", "SamplerConfig", "SamplerRollout",
    "STATE_DIM", "VELOCITY_DIM", "StateNormalizer", "pack_state", "unpack_state",
]
