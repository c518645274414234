"""SERL: structure evolution by RL, distillation, sweeps and evaluation."""
