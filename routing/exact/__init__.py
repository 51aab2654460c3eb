"""Exact methods: every feasible sortie (Held-Karp), DP over subsets, set partitioning
(HiGHS MILP), LP pricing with reduced-cost fixing."""
