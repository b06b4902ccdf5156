"""Inverse kinematics for NICOL's arms: GAIKPy and the baselines it is measured against, behind one interface.

Importing the package registers every solver, so `make_solver(name, side, rng)` finds them all.
"""

from nicol.skills.ik import bio_ik as bio_ik
from nicol.skills.ik import gaikpy as gaikpy
from nicol.skills.ik import gaikpy_fast as gaikpy_fast
from nicol.skills.ik import kdl as kdl
from nicol.skills.ik import placo_ik as placo_ik
from nicol.skills.ik import pybullet_ik as pybullet_ik
from nicol.skills.ik import tracik as tracik
