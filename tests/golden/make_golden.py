"""Record the golden set: ``PYTHONPATH=. python -m tests.golden.make_golden``.

Run once on the code before a refactor; ``tests/test_golden.py`` replays the file after it.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from tests.golden.cases import energy_cases, plan_cases, plan_summary, run

OUT = Path(__file__).with_name("golden.json")


def main() -> int:
    """Run every case and write ``golden.json``."""
    record: dict = {"plans": {}, "energy": {}}
    for name, body in plan_cases():
        answer = run("plan", body)
        record["plans"][name] = {"request": body, "expected": plan_summary(answer, body)}
        print(name, answer["status"], answer["method"], answer["stop_reason"], file=sys.stderr)
    for name, kind, body in energy_cases():
        answer = run(kind, body)
        answer.pop("runtime_s", None)
        record["energy"][name] = {"kind": kind, "request": body, "expected": answer}
        print(name, kind, file=sys.stderr)
    OUT.write_text(json.dumps(record, indent=1, sort_keys=True) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
