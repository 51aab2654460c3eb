"""The problem and how it is priced: problem data, the one cost model, the result."""
