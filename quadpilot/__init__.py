"""quadpilot: learned quadrotor position control, from PyBullet to bit-exact C over MAVLink."""
