"""The reference reconstruction core: Neuralangelo (hash-grid SDF, NeuS rendering, numerical
gradients, coarse-to-fine levels) and its ablations. Entry points: `recon.config.make_config`,
`recon.train.train`, `recon.schedule.step_state`, the `recon-train` command (recon/cli.py).
See docs/recon.md."""
