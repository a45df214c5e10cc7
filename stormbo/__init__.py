"""stormbo: stormwater control strategies by Bayesian optimization, with their uncertainty.

The package root imports nothing heavy: simulation workers import ``stormbo.envs`` only,
and must start without torch. It hides one third-party warning a user of the library would
otherwise see on every run (:data:`THIRD_PARTY_WARNINGS`); our own warnings show.
"""

import re as _re
import warnings as _warnings

__version__ = "0.1.0"

#: Third-party warnings stormbo hides, ``(start of the message, category)``: torch's deprecation
#: of ``torch.jit.script``, raised when gpytorch is imported (a DeprecationWarning up to torch
#: 2.13, a FutureWarning from 2.14), about code neither stormbo nor its user can change.
THIRD_PARTY_WARNINGS: tuple[tuple[str, type[Warning]], ...] = (
    ("`torch.jit.script` is deprecated", FutureWarning),
    ("`torch.jit.script` is deprecated", DeprecationWarning),
)
for _message, _category in THIRD_PARTY_WARNINGS:
    _warnings.filterwarnings("ignore", message=_re.escape(_message), category=_category)
