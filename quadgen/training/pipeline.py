"""The public training API shared by every in-between method (our generator, RSMT, the next baseline).

A method trains a chain of networks (PAE -> phases -> CMoE -> sampler, ...)
into one output directory; this package holds everything about that chain that
does not depend on the method, one concept per module, and this module names it
in one place:

* :mod:`~quadgen.training.context` -- :class:`TrainingContext`, the data, robot
  constants and directories of one run;
* :mod:`~quadgen.training.networks` -- train one network: :func:`network_spec` /
  :func:`finished_model` (the ``spec.json`` that refuses a changed
  configuration), :func:`train_network` (the resumable
  :class:`~quadgen.training.trainer.Trainer` run that writes ``model.pt``), and
  the per-network recipes :func:`train_pae_network`, :func:`train_cmoe_network`,
  :func:`train_sampler_network` whose method specific parts (PAE input, losses,
  extra spec entries) are arguments;
* :mod:`~quadgen.training.phases` -- :func:`compute_phases_cached`,
  :func:`load_phases`, :func:`frames_with_phases`;
* :mod:`~quadgen.training.documents` -- model files and run documents:
  :func:`load_model`, :func:`model_info`, :func:`read_model_doc`,
  :func:`network_entries`, :func:`data_licences`, JSON-able configs;
* :mod:`~quadgen.training.runtime` -- seeds, threads and device;
* :mod:`~quadgen.training.trained_model` -- :class:`TrainedInbetweenModel`, the
  networks of a run document frozen for inference (``Generator`` and
  ``RSMTModel`` extend it).

:mod:`quadgen.training.generator` (the paper's generator) and
:mod:`quadgen.baselines.rsmt` (the Table I baseline, Song et al. 2023) are
both written against it; neither reaches into the other's internals.
"""

from __future__ import annotations

from quadgen.training.context import MethodConfig, MetricsFn, PhasesFn, TrainingContext, prefixed_metrics
from quadgen.training.documents import (
    check_spec,
    config_dict,
    config_from_dict,
    data_licences,
    jsonable,
    load_model,
    model_info,
    n_parameters,
    network_entries,
    read_model_doc,
)
from quadgen.training.networks import (
    PAELoss,
    cmoe_spec_extra,
    effective_transition_range,
    finished_model,
    network_spec,
    pae_spec_extra,
    sampler_spec_extra,
    train_cmoe_network,
    train_network,
    train_pae_network,
    train_sampler_network,
)
from quadgen.training.phases import compute_phases_cached, frames_with_phases, load_phases
from quadgen.training.runtime import build_seeded, draw_seed, seeded, to_device, torch_threads
from quadgen.training.trained_model import TrainedInbetweenModel

__all__ = [
    # context
    "MethodConfig", "MetricsFn", "PhasesFn", "TrainingContext", "prefixed_metrics",
    # model files and run documents
    "check_spec", "config_dict", "config_from_dict", "data_licences", "jsonable", "load_model", "model_info",
    "n_parameters", "network_entries", "read_model_doc",
    # one network
    "PAELoss", "cmoe_spec_extra", "effective_transition_range", "finished_model", "network_spec", "pae_spec_extra",
    "sampler_spec_extra", "train_cmoe_network", "train_network", "train_pae_network", "train_sampler_network",
    # phases
    "compute_phases_cached", "frames_with_phases", "load_phases",
    # seeds, threads, device
    "build_seeded", "draw_seed", "seeded", "to_device", "torch_threads",
    # the trained model
    "TrainedInbetweenModel",
]
