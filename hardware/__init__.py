"""The body: robot model, one small interface per part, and the sim / real / emulated backends."""
