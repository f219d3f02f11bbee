"""RL methods: TaEc-RL (SAC over latent skills) and its baselines, on Stable-Baselines3.

Where things are: :mod:`~taec.methods.skill_env` (skill and action-repeat wrappers),
:mod:`~taec.methods.common` (the BEV + speed encoder, iteration counting),
:mod:`~taec.methods.sac_shared` (SAC with one encoding per batch),
:mod:`~taec.methods.agents` (each method's env stack and learner),
:mod:`~taec.methods.evaluate` (fixed-seed evaluation), :mod:`~taec.methods.run` (one
run: curve, checkpoints, resume), :mod:`~taec.methods.checkpoint` and
:mod:`~taec.methods.experiment` (a cell of seeds and its outputs).
"""
