"""The exact answers of small plans, kept per worker process (an LRU of proven optima)."""

from __future__ import annotations

import hashlib
from collections import OrderedDict

from app.schemas.routes import (
    PlanRequest,
    PlanResponse,
)

# Exact answers of small plans, per worker process: a repeated request (a dashboard
# refreshing, a client retrying) is answered without building or solving the problem again.
# Only proven-optimal answers (baselines too) are kept: those depend on the request alone.
EXACT_CACHE_SIZE = 64


EXACT_CACHE_SIZE = 64
EXACT_CACHE_MAX_DELIVERIES = 50


EXACT_CACHE_MAX_DELIVERIES = 50
EXACT_ANSWERS: OrderedDict[str, PlanResponse] = OrderedDict()



def answer_key(req: PlanRequest) -> str | None:
    """The exact-answer cache key of a small plan request (None: not cached)."""
    if len(req.deliveries) > EXACT_CACHE_MAX_DELIVERIES:
        return None
    blob = req.model_dump_json(by_alias=True)
    return hashlib.sha256(blob.encode()).hexdigest()
