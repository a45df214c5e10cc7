r"""Storm ensembles written into a network's rain gages: :class:`StormEnsemble`.

- :mod:`~stormbo.storms.ensemble`: the ensemble (SCS depths, perturbed design storms, your events);
- :mod:`~stormbo.storms.hyetographs`: design hyetographs (SCS types, NOAA Atlas 14 depths);
- :mod:`~stormbo.storms.events`: event files of your own (CSV of time and intensity);
- :mod:`~stormbo.storms.gages`: the network's rain gages.

Torch-free: the ensembles are written into ``.inp`` copies inside the simulation workers.
"""

from stormbo.storms.ensemble import StormEnsemble

__all__ = ["StormEnsemble"]
