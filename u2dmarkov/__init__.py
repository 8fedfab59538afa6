"""u2dmarkov: cellular UAV-to-device communications, after Wu, Zhang, Wu and Song.

Formulas broadcast like ``scipy.special``; modules follow the paper's sections
(``params``, ``channel``, ``fading``, ``sensing``, ``transmission``, ``chain``,
``simulate``, ``env``, ``dqn``, ``baselines``).
"""
from .params import Params

__version__ = "0.1.0"

__all__ = ["Params"]
