"""The pybullet simulator backend: NICOL at its table, objects, a simulated person, cameras."""

from nicol.hardware.native_output import quiet_native_output

with quiet_native_output((1, 2)):  # pybullet announces its build time on import
    import pybullet  # noqa: F401
