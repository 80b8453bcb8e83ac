"""MLflow model-from-code of the trained generator (logged by ``tasks.generator``).

MLflow stores this file's source, not a pickle: loading the model runs this
code, which rebuilds the four networks from the ``generator`` artifact
(``generator.json`` and each network's ``model.pt`` state dict, read with
``weights_only=True``). Input: packed rows ``[start (21), target (21), style
one-hot (G)]`` (:class:`quadgen.models.export.InbetweenExport`); output:
``(B, n_frames, 21)`` generated states, ``n_frames`` from the model config.
"""

import numpy as np
import torch
from mlflow.models import set_model
from mlflow.pyfunc import PythonModel

from quadgen.models.export import InbetweenExport
from quadgen.stages.generate import load_generator


class InbetweenGenerator(PythonModel):
    def load_context(self, context):
        n_frames = int((context.model_config or {}).get("n_frames", 40))
        self.export = InbetweenExport(load_generator(context.artifacts["generator"]), n_frames=n_frames).eval()

    def predict(self, context, model_input, params=None):
        with torch.no_grad():
            return self.export(torch.as_tensor(np.asarray(model_input, dtype=np.float32))).numpy()


set_model(InbetweenGenerator())
