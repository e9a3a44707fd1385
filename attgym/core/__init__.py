"""Pure numerical layer: functions of NumPy arrays in SI units, no RL framework."""
