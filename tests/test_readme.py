"""The README's commands, as a new user copies them, must not write into the checkout."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
_OUTPUT_FLAGS = ("--png", "--geojson", "--html", "--schedule-csv", "--out")


def _commands() -> list[str]:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    return [m.group(1) for m in re.finditer(r"^\$ (.*droneroute .*)$", text, re.M)]


def _ignored(path: str) -> bool:
    run = subprocess.run(["git", "check-ignore", "-q", path], cwd=ROOT, check=False)
    return run.returncode == 0


def test_readme_commands_write_only_to_ignored_folders() -> None:
    outputs = []
    for cmd in _commands():
        words = cmd.split()
        outputs += [words[i + 1] for i, w in enumerate(words[:-1]) if w in _OUTPUT_FLAGS]
    assert any(o.endswith(".png") for o in outputs), "the plan command lost its --png"
    for path in outputs:
        # Either an ignored output folder or a temporary one; never a tracked file such as
        # docs/plan_davis.png, nor a stray file at the checkout's root.
        assert path.startswith(("/tmp/", "$TMPDIR")) or _ignored(path), path
