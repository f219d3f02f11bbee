"""The skill VAE, the paper's Sec. III-B: skills of T steps <-> a Gaussian latent z.

:mod:`~taec.vae.model` (the LSTM encoder q(z|tau), the autoregressive LSTM decoder of T
controls integrated by :mod:`taec.kinematics`, the ELBO), :mod:`~taec.vae.train`
(training with checkpoints, on the library of :mod:`taec.skills`) and
:mod:`~taec.vae.figures` (reconstructions, the paper's Fig. 9 latent map). This file
imports nothing, so that ``taec.vae.model`` alone is what RL loads.
"""
