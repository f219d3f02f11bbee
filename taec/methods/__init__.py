"""RL methods: TaEc-RL (SAC over latent skills) and its baselines, on Stable-Baselines3."""
