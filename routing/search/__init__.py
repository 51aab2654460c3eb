"""The heuristic: construction, the sortie pool, PyVRP segments, union neighbourhoods,
sectors for large instances."""
