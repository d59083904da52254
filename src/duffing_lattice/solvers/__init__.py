"""Solvers: the scipy reference path and the public ``simulate`` / ``steady_state``."""
