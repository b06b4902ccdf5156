"""Drivers for the real robot's devices."""
