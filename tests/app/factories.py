"""Requests shared by the app's tests (one place: a change to the contract is made once)."""

from __future__ import annotations


def plan_body(n: int = 10, time_limit_s: float = 2.0, method: str = "auto") -> dict:
    """A plan of ``n`` deliveries around a Davis hub for two octocopters."""
    return {
        "depot": {"id": "hub", "lat": 38.54, "lon": -121.76},
        "deliveries": [
            {
                "id": f"p{i}",
                "lat": 38.54 + 0.008 * (i % 5) - 0.016,
                "lon": -121.76 + 0.01 * (i // 5) - 0.01,
                "payload_kg": round(0.3 + 0.1 * (i % 7), 2),
            }
            for i in range(n)
        ],
        "fleet": [{"drone": "octo-16", "count": 2}],
        "objective": "energy",
        "solver": {"method": method, "time_limit_s": time_limit_s},
    }
