"""Training (torch): PPO, the three-stage trainer and plain-data checkpoints."""
