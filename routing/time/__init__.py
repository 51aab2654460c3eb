"""Time: plans with windows, shifts and swaps (exact labelling, heuristic repair) and the
schedule of sorties on drones."""
