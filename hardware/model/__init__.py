"""NICOL's kinematics table, the URDF generated from it, and kinematics on placo."""
