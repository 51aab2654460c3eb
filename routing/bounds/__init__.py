"""Lower bounds: spanning and capacity (radial) bounds, column generation with rounded
capacity cuts, the per-sector bound."""
