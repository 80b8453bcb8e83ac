"""MLflow model-from-code of an exported AMP policy (logged by ``tasks.amp``).

MLflow stores this file's source, not a pickle: loading the model runs this
code, which reads the TorchScript policy artifact (weights and graph, no
Python objects). Input (N, 48) observations, output (N, 12) joint targets.
"""

import numpy as np
import torch
from mlflow.models import set_model
from mlflow.pyfunc import PythonModel

from quadgen.rl.export import load_policy


class TorchScriptPolicy(PythonModel):
    def load_context(self, context):
        self.policy = load_policy(context.artifacts["torchscript"])

    def predict(self, context, model_input, params=None):
        obs = torch.as_tensor(np.asarray(model_input, dtype=np.float32))
        return self.policy(obs).numpy()


set_model(TorchScriptPolicy())
