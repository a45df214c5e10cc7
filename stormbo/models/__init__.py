r"""Gaussian-process surrogates of stormbo (paper Sections 3.1 and 3.3).

- ``HomoscedasticGP``: squared-exponential GP with one noise level.
- ``MostLikelyHeteroscedasticGP``: Algorithm 2, input-dependent noise.
- ``stormbo.models.utils``: what both share (data checks, kernel, jitter-retrying fit).
"""

from stormbo.models.heteroscedastic import MostLikelyHeteroscedasticGP
from stormbo.models.homoscedastic import HomoscedasticGP
from stormbo.models.utils import ModelFitError

#: name -> model class: the ``model`` option of BO and the models of the UQ experiment.
MODELS = {"gp": HomoscedasticGP, "mlhgp": MostLikelyHeteroscedasticGP}

__all__ = ["MODELS", "HomoscedasticGP", "ModelFitError", "MostLikelyHeteroscedasticGP"]
