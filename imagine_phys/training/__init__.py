"""Training IMAGINE agents: configuration presets, the training loop (Algorithm 1), evaluation, run directories."""
