"""taec: TaEc-RL reproduced on highway-env.

Modules, in pipeline order: :mod:`taec.params` (the validated config),
:mod:`taec.lattice` (cubic spirals), :mod:`taec.speed_profile` (cubic v(t)),
:mod:`taec.compose` (raw trajectories), :mod:`taec.library` (slicing and filtering),
:mod:`taec.plots` (figures) and :mod:`taec.io` (atomic output).
"""

__version__ = "0.1.0"
