"""Peer models (Pinocchio, MuJoCo) of the same robot, for tests and benchmarks."""
