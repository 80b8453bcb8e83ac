"""The feasibility gate for expert clips (issue 21): can a robot follow this clip as a gait?

* :mod:`.config` the thresholds per gait (``FeasibilityConfig``, the profiles' ``data.feasibility``);
* :mod:`.com` the whole-body centre of mass from the URDF inertials;
* :mod:`.support` the signed distance of a point to the support polygon of the feet down;
* :mod:`.measures` every per-frame measurement of a clip;
* :mod:`.gate` per-clip figures, checks and verdicts, for one clip or a whole dataset;
* :mod:`.report` the CSV / Markdown report and the MLflow metrics.

Import from the submodules (``from quadgen.data.feasibility.gate import gate_clip``): the package
imports nothing, so that the profile schema reads :mod:`.config` without torch, and so that each stage's
import closure (its cache key's code fingerprint) sees exactly the gate modules it uses.
"""
