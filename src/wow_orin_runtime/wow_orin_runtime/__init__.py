"""Shared plumbing of the Wow Orin node executables (sim, policy, hardware, bag tools)."""
