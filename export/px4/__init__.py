"""`quadpilot export px4`: a policy as a PX4 external module (see README.md here)."""
