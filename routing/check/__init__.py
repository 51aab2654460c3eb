"""Independent checks: every plan re-priced and every limit re-checked, energies and times."""
