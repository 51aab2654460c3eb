"""Issue 22: a batch whose output disk fills keeps what it wrote, says why, and a summary."""

from __future__ import annotations

import errno
import json
from pathlib import Path

import app.jobs.batch as batch
from app.cli.main import main

OPT = {"kind": "optimum", "request": {"drone": "m100", "payload_kg": 0.5}}


def test_a_full_output_disk_is_a_clear_error_with_a_summary(tmp_path: Path, monkeypatch,
                                                            capsys) -> None:
    src = tmp_path / "day.jsonl"
    src.write_text("\n".join(json.dumps({**OPT, "id": f"j{i}"}) for i in range(4)) + "\n")
    out = tmp_path / "out"
    real = batch.write_json_atomic
    written: list[str] = []

    def filling(path: Path, data: object) -> None:
        # The disk has room for the first result only; every later write (results, and
        # the summary's temporary copy) fails as a full disk does.
        if written:
            raise OSError(errno.ENOSPC, "No space left on device")
        real(path, data)
        written.append(path.name)

    monkeypatch.setattr(batch, "write_json_atomic", filling)
    code = main(["batch", str(src), "--out", str(out), "--workers", "1", "--quiet"])
    assert code == 1
    captured = capsys.readouterr()
    assert "No space left on device" in captured.err and "resume" in captured.err
    printed = json.loads(captured.out)
    assert printed["counts"]["succeeded"] == 1 and printed["counts"]["pending"] == 3
    assert any("No space left" in e["detail"] for e in printed["errors"])
    summary = json.loads((out / "summary.json").read_text())  # written in place
    assert summary["counts"] == printed["counts"] and summary["finished"] is False
    assert (out / f"{written[0]}").exists()
    # Room again: the resume runs only what was not kept.
    monkeypatch.setattr(batch, "write_json_atomic", real)
    assert main(["batch", str(src), "--out", str(out), "--workers", "1", "--quiet"]) == 0
    again = json.loads(capsys.readouterr().out)
    assert (again["ran"], again["skipped"]) == (3, 1)
