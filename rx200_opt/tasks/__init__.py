"""The report's pick-and-place state machine and tasks 1-5 (section II.D, Algorithms 3-4), simulated."""
