"""The application layer: modules that take a whole profile (:class:`quadgen.stages.config.QuadgenConfig`).

``config`` loads and validates a profile; ``data_prep``, ``generate``, ``policy`` and ``evaluation`` are
the stage functions the tasks call (data preparation, the generator's user API, one AMP policy, one
policy in one simulator); ``locate`` resolves ``latest`` / paths / MLflow run ids; ``ops_config`` the
operations sections of a profile. The library below takes component configs only.
"""
