"""Running a plan: the trainers (the contract, recon, commands), executors, run folders and
the environment each run records."""
