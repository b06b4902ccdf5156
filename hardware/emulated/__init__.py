"""Byte-level emulators of the real devices, driven by the real drivers (product code, usable as a backend)."""
