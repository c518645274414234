"""Unitree A1 driver for Wow Orin: protocol, transports, transmissions, safety, hw node."""
