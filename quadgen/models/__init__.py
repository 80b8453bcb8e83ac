"""Motion generator networks of the paper (PAE, CMoE decoder, sampler, phase predictor).

Import the modules themselves: :mod:`quadgen.models.config` (the networks' config dataclasses,
torch-free, read by the profile schema), :mod:`quadgen.models.state_layout` (the frame state's
sizes), :mod:`quadgen.models.state`, :mod:`quadgen.models.pae`, :mod:`quadgen.models.cmoe`,
:mod:`quadgen.models.sampler`, :mod:`quadgen.models.phase_predictor`,
:mod:`quadgen.models.registry` (``build_model``, ``checkpoint``, ``from_checkpoint``). The package
imports nothing, so loading a profile needs no torch.
"""
