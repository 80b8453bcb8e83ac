"""Baselines the paper compares against (Table I: RSMT retrained on the same quadruped data).

Import the modules themselves: :mod:`quadgen.baselines.config` (``RSMTConfig``,
``rsmt_from_generator``, torch-free, read by the profile schema), :mod:`quadgen.baselines.rsmt`
(``train_rsmt``, ``load_rsmt``), :mod:`quadgen.baselines.interpolation`; see
``docs/RSMT_DIFFERENCES.md``. The package imports nothing, so loading a profile needs no torch.
"""
