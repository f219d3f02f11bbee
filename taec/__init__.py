"""taec: TaEc-RL reproduced on highway-env.

Packages, in pipeline order: :mod:`taec.params` (the validated config),
:mod:`taec.skills` (the skill library, paper III-A), :mod:`taec.kinematics` (the
kinematic bicycle that skills, the decoder and the simulator share), :mod:`taec.vae`
(the skill VAE, III-B), :mod:`taec.envs` (scenarios, route, reward, BEV, traffic),
:mod:`taec.methods` (TaEc-RL and the baselines, training runs, checkpoints; III-C),
:mod:`taec.recording` (MCAP and Rerun rollouts), :mod:`taec.report` (tables, figures
and the paper's claims). Ground floor: :mod:`taec.executor` (local or Ray fan-out),
:mod:`taec.figures` (matplotlib set-up), :mod:`taec.io` (atomic output) and
:mod:`taec.inputs` (clear errors on damaged inputs).
"""

__version__ = "0.1.0"
