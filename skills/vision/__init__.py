"""Vision: find the grasp object on the table from NICOL's eye cameras."""
