"""JSBSim side of Wingman: adapter, frames, Appendix A inversion, inner loops, aircraft files."""
