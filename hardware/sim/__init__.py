"""The pybullet simulator backend: NICOL at its table, objects, a simulated person, cameras."""

from nicol.hardware.native_output import import_quietly

import_quietly("pybullet")  # it announces its build time on import: the modules below import it silently
