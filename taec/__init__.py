"""taec: TaEc-RL reproduced on highway-env.

Modules, in pipeline order: :mod:`taec.params` (the validated config),
:mod:`taec.lattice` (cubic spirals), :mod:`taec.speed_profile` (cubic v(t)),
:mod:`taec.compose` (raw trajectories), :mod:`taec.library` (slicing and filtering),
:mod:`taec.kinematics` and :mod:`taec.vae` / :mod:`taec.vae_train` (the skill VAE),
:mod:`taec.envs` (scenarios, route, reward, BEV), :mod:`taec.methods` (TaEc-RL and the
baselines, training runs, checkpoints), :mod:`taec.executor` (local or Ray fan-out),
:mod:`taec.plots` (figures) and :mod:`taec.io` (atomic output).
"""

__version__ = "0.1.0"
