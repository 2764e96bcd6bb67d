"""One run: scenarios, plants, the simulation loop, metrics and the "held" criterion."""
