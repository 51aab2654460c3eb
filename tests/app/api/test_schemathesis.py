"""Property-based tests of the whole OpenAPI schema, in-process over the ASGI app.

schemathesis generates valid and invalid requests for every operation and checks each
answer: no 5xx, every status and content type declared, every body valid against its
schema, invalid input rejected, and protected routes refusing requests without a key.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import pytest
import schemathesis
from hypothesis import HealthCheck, settings
from schemathesis.checks import not_a_server_error
from schemathesis.config import SchemathesisConfig

from app.main import create_app
from tests.conftest import service_settings

KEY = "schemathesis-key"
EXAMPLES_PER_OPERATION = 15
MIN_CASES = 1000

_tmp = Path(tempfile.mkdtemp(prefix="droneroute-schemathesis-"))
APP = create_app(
    service_settings(
        _tmp,
        api_keys=KEY,
        # Keep generated plans quick: the caps are part of the contract being tested.
        sync_plan_max_time_limit_s=0.5,
        sync_plan_max_deliveries=6,
        job_max_time_limit_s=1.0,
        job_grace_s=1.0,
    )
)

CONFIG = SchemathesisConfig.from_dict(
    {
        "checks": {
            # Valid JSON can still be physically infeasible (payload above the preset's
            # max_payload_kg, a drone the rotors cannot lift): a 422 naming the limit is the
            # contract's answer there, which JSON Schema cannot express.
            "positive_data_acceptance": {
                "expected-statuses": ["2xx", "404", "409", "422", "503", "504"]
            },
            # Invalid data may also be refused for its size before it is parsed: a body
            # beyond DRONEROUTE_MAX_BODY_BYTES (schemathesis exceeding a maxItems) is a 413.
            "negative_data_rejection": {
                "expected-statuses": ["400", "401", "404", "405", "409", "413", "415", "422"]
            },
        }
    }
)
schema = schemathesis.openapi.from_asgi("/openapi.json", APP, config=CONFIG)
CASES: list[str] = []


@pytest.mark.slow
@schema.parametrize()
@settings(
    max_examples=EXAMPLES_PER_OPERATION,
    deadline=None,
    suppress_health_check=list(HealthCheck),
    derandomize=True,
)
def test_api_conforms_to_schema(case) -> None:
    CASES.append(case.operation.label)
    # /readyz's documented answer while the workers warm up (each ASGI call here may start
    # the app afresh) is a 503 problem: its schema is still checked, the 5xx check is not.
    excluded = [not_a_server_error] if case.operation.path == "/readyz" else []
    case.call_and_validate(headers={"X-API-Key": KEY}, excluded_checks=excluded)


@pytest.mark.slow
def test_enough_cases_ran() -> None:
    """The schema tests above (collected first) generated at least a thousand cases."""
    if not CASES:
        pytest.skip("run together with test_api_conforms_to_schema")
    print(f"schemathesis: {len(CASES)} cases over {len(set(CASES))} operations")
    assert len(CASES) >= MIN_CASES, len(CASES)
    assert len(set(CASES)) >= 13  # every operation was exercised
