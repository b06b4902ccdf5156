"""py-trees leaves that wrap skills, clock-aware decorators, the node registry and the scenario loader."""
