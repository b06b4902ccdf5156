"""What the robot can do, backend-agnostic, one verb each."""
