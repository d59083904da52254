"""Analysis: steady-state labels, amplitudes and harmonics, localization, statistics, the 1-DOF response."""
