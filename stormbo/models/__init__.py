r"""Gaussian-process surrogates of stormbo (paper Sections 3.1 and 3.3).

- ``HomoscedasticGP``: squared-exponential GP with one noise level.
- ``MostLikelyHeteroscedasticGP``: Algorithm 2, input-dependent noise.
- ``stormbo.models.composite``: one GP per term of a known sum (composite BO).
- ``stormbo.models.over_storms``: a GP of (decision, storm) as a model of the decision under
  every storm (risk-aware BO).
- ``stormbo.models.utils``: what the GPs share (data checks, kernel, jitter-retrying fit).

One GP, three defaults: the difference is stated here, once, and each caller reads
:data:`GP_DEFAULTS` (the measurements: ``docs/decisions.md``, "Dimension-scaled priors (MAP)
for the GP" and "Risk-aware BO's GP").

==================================  ==============================  ==========================================
caller                              GP options (``GP_DEFAULTS``)    why
==================================  ==============================  ==========================================
``HomoscedasticGP`` itself          none: maximum likelihood, no    the paper's fit (Eq. log-like)
(``"model"``)                       priors, no warp
``BayesianOptimization``            ``priors="dim-scaled"``: MAP    A/B, gamma, 30 seeds: median best 354.5
(``"bo"``, ``model="gp"``; its      under BoTorch's dimension-      against 996.9 without priors, 22 wins of
composite GPs are BoTorch's         scaled priors (Hvarfner et al.  30, Wilcoxon p = 0.0024; the five-problem
``SingleTaskGP`` with the same)     2024)                           suite 31 wins, 13 losses, p = 0.007
``RiskAwareBO`` (``"risk-bo"``)     ``input_warping=True``: no      theta's performance falls steeply over the
                                    priors, a learned Kumaraswamy   first 16% of the opening and is flat after
                                    warp of the inputs              it; without the warp Algorithm 2 did not
                                                                    converge on the storm ensemble (``stormbo
                                                                    uq``) and the MLH-GP's noise-std error was
                                                                    0.47. The priors were not A/B-tested there.
==================================  ==============================  ==========================================

A default changes only by an A/B over seeds (``benchmarks/bo_ab.py``).
"""

from stormbo.models.heteroscedastic import MostLikelyHeteroscedasticGP
from stormbo.models.homoscedastic import HomoscedasticGP
from stormbo.models.utils import ModelFitError

#: name -> model class: the ``model`` option of BO and the models of the UQ experiment.
MODELS = {"gp": HomoscedasticGP, "mlhgp": MostLikelyHeteroscedasticGP}

#: The options of :class:`HomoscedasticGP` each caller sets by default (the table above):
#: ``"model"`` the class's own, ``"bo"`` BayesianOptimization's (``model="gp"``), ``"risk-bo"``
#: RiskAwareBO's. A caller's ``model_options`` override them key by key (:func:`gp_options`).
GP_DEFAULTS: dict[str, dict] = {
    "model": {},
    "bo": {"priors": "dim-scaled"},
    "risk-bo": {"input_warping": True},
}


def gp_options(caller: str, options: dict | None = None) -> dict:
    r"""The GP options of ``caller`` (a key of :data:`GP_DEFAULTS`): ``options`` (a copy), and
    each default they leave out.

    Example:
        >>> gp_options("bo", {"ard": False})
        {'ard': False, 'priors': 'dim-scaled'}
    """
    merged = dict(options or {})
    for key, value in GP_DEFAULTS[caller].items():
        merged.setdefault(key, value)
    return merged


__all__ = ["GP_DEFAULTS", "MODELS", "HomoscedasticGP", "ModelFitError", "MostLikelyHeteroscedasticGP", "gp_options"]
