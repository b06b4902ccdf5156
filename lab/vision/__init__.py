"""Offline vision: eye-picture datasets from the simulator, training the models, and evaluating them."""
