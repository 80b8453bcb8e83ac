"""AMP policy learning on rsl-rl 5.5.1 (Escontrela et al. 2022).

* :mod:`quadgen.rl.motion_library` expert (s, s') pairs and reference states
* :mod:`quadgen.rl.discriminator`  the LSGAN discriminator and style reward
* :mod:`quadgen.rl.replay_buffer`  policy transitions for the discriminator
* :mod:`quadgen.rl.amp_ppo`        ``AMPPPO``, an rsl-rl PPO subclass
* :mod:`quadgen.rl.config`         dataclass config and ``rsl_rl_train_cfg``
* :mod:`quadgen.rl.runner`         ``make_runner`` / ``train`` (atomic checkpoints, resume)
* :mod:`quadgen.rl.mlflow_writer`  rsl-rl log writer for MLflow
* :mod:`quadgen.rl.export`         TorchScript / ONNX export and loading

Submodules are imported on use (rsl-rl, MLflow and ONNX are only loaded where needed).
"""
