"""Baselines the paper compares against (Table I: RSMT retrained on the same quadruped data).

``from quadgen.baselines import rsmt_from_generator, train_rsmt, load_rsmt`` is the
usual entry point; see :mod:`quadgen.baselines.rsmt` and
``docs/RSMT_DIFFERENCES.md``.
"""

from quadgen.baselines.rsmt import (
    RSMT_FORMAT,
    RSMTConfig,
    RSMTModel,
    keypoint_velocity,
    load_rsmt,
    rsmt_from_generator,
    train_rsmt,
)

__all__ = ["RSMT_FORMAT", "RSMTConfig", "RSMTModel", "keypoint_velocity", "load_rsmt", "rsmt_from_generator", "train_rsmt"]
