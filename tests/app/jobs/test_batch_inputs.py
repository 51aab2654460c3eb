"""Batch inputs: files, folders, JSON Lines, ids, and the inputs that stop a run (exit 2)."""

from __future__ import annotations

import io
import json
import re
from pathlib import Path

import pytest

from app.cli.main import main
from app.jobs.batch import BatchInputError, derived_id, id_problem, load_jobs

OPT = {"kind": "optimum", "request": {"drone": "m100", "payload_kg": 0.5}}


def _write(path: Path, value: object) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(value), encoding="utf-8")
    return path


def _jsonl(path: Path, lines: list[object | str]) -> Path:
    text = "\n".join(x if isinstance(x, str) else json.dumps(x) for x in lines) + "\n"
    path.write_text(text, encoding="utf-8")
    return path


def _errors(exc: pytest.ExceptionInfo[BatchInputError]) -> list[tuple[str, str]]:
    return [(e["type"], e["loc"][0]) for e in exc.value.body["errors"]]


def test_folder_is_read_sorted_with_ids_from_stems_and_lines(tmp_path: Path) -> None:
    folder = tmp_path / "in"
    _write(folder / "b.json", OPT)
    _write(folder / "a.json", {**OPT, "id": "explicit"})
    _jsonl(folder / "day.jsonl", [OPT, "", "   ", {**OPT, "id": "x1"}, OPT])
    _write(folder / "notes.txt", "ignored")
    _write(folder / ".hidden.json", OPT)
    (folder / "sub").mkdir()
    _write(folder / "sub" / "deep.json", OPT)  # folders are not recursive

    jobs = load_jobs([str(folder)])

    assert [j.id for j in jobs] == ["explicit", "b", "day-1", "x1", "day-5"]
    assert jobs[2].source.endswith("day.jsonl:1")
    # A derived id is written into the envelope (first), an explicit one is kept as is.
    assert list(jobs[1].envelope) == ["id", "kind", "request"]
    assert jobs[1].envelope["id"] == "b"
    assert jobs[0].envelope == {**OPT, "id": "explicit"}


def test_json_array_and_stdin_and_same_file_twice(tmp_path: Path) -> None:
    arr = _write(tmp_path / "arr.json", [OPT, {**OPT, "id": "named"}])
    stdin = io.StringIO(json.dumps(OPT) + "\n\n" + json.dumps(OPT) + "\n")
    # The same file named directly and through its folder is one input, not duplicates.
    jobs = load_jobs([str(arr), str(tmp_path), "-"], stdin=stdin)
    assert [j.id for j in jobs] == ["arr-1", "named", "stdin-1", "stdin-3"]


def test_digest_tracks_the_envelope_not_the_source(tmp_path: Path) -> None:
    a = load_jobs([str(_write(tmp_path / "one" / "j.json", OPT))])[0]
    b = load_jobs([str(_write(tmp_path / "two" / "j.json", OPT))])[0]
    c = load_jobs([str(_write(tmp_path / "three" / "j.json", {**OPT, "kind": "range"}))])[0]
    assert a.digest == b.digest != c.digest


def test_malformed_envelopes_are_jobs_not_input_errors(tmp_path: Path) -> None:
    path = _jsonl(tmp_path / "m.jsonl", [{"request": {}}, [1, 2], 7, {"kind": "nope"}])
    jobs = load_jobs([str(path)])
    assert [j.id for j in jobs] == ["m-1", "m-2", "m-3", "m-4"]
    assert jobs[1].envelope == [1, 2]  # a non-object is passed on untouched, to fail in run_job


def test_duplicate_ids_are_all_reported_with_both_places(tmp_path: Path) -> None:
    _write(tmp_path / "in" / "p.json", {**OPT, "id": "dup"})
    _jsonl(tmp_path / "in" / "q.jsonl", [{**OPT, "id": "dup"}, OPT, {**OPT, "id": "q-2"}])
    with pytest.raises(BatchInputError) as exc:
        load_jobs([str(tmp_path / "in")])
    errors = exc.value.body["errors"]
    # An explicit id never collides with a derived one (line 2's q-2 steps aside to q-2-2).
    assert [e["type"] for e in errors] == ["duplicate_id"]
    assert "'dup'" in errors[0]["msg"] and "p.json" in errors[0]["msg"]
    assert errors[0]["loc"][0].endswith("q.jsonl:1")
    (tmp_path / "in" / "p.json").unlink()
    assert [j.id for j in load_jobs([str(tmp_path / "in")])] == ["dup", "q-2-2", "q-2"]


def test_unusable_inputs_are_reported_together(tmp_path: Path) -> None:
    bad_json = tmp_path / "broken.json"
    bad_json.write_text('{"kind": "optimum",', encoding="utf-8")
    lines = _jsonl(tmp_path / "l.jsonl", [OPT, "{not json", {**OPT, "id": "../etc"}])
    _write(tmp_path / "r.json", {**OPT, "id": "summary"})
    _write(tmp_path / "n.json", {**OPT, "id": 5})
    binary = tmp_path / "bin.json"
    binary.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(BatchInputError) as exc:
        load_jobs([str(bad_json), str(lines), str(tmp_path / "r.json"), str(tmp_path / "n.json"),
                   str(binary), str(tmp_path / "missing.json")])
    assert sorted(_errors(exc)) == sorted(
        [
            ("malformed_json", str(bad_json)),
            ("malformed_json", f"{lines}:2"),  # a broken line is named, even though it
            ("unsafe_id", f"{lines}:3"),  # would only fail its own job in a run
            ("unsafe_id", str(tmp_path / "r.json")),
            ("unsafe_id", str(tmp_path / "n.json")),
            ("unreadable", str(binary)),
            ("not_found", str(tmp_path / "missing.json")),
        ]
    )
    assert exc.value.body["title"] == "Unusable batch input"
    assert "(and 6 more)" in exc.value.body["detail"]


def test_a_malformed_json_lines_line_fails_that_job_alone(tmp_path: Path, capsys) -> None:
    src = _jsonl(tmp_path / "day.jsonl", [OPT, '{"kind": "optimum", "request": {', OPT])
    jobs = load_jobs([str(src)])
    assert [j.id for j in jobs] == ["day-1", "day-2", "day-3"]
    assert jobs[1].error is not None and jobs[0].error is None
    out = tmp_path / "out"
    argv = ["batch", str(src), "--out", str(out), "--workers", "1", "--quiet"]
    assert main(argv) == 1
    summary = json.loads(capsys.readouterr().out)
    assert summary["counts"] == {"succeeded": 2, "failed": 1, "pending": 0}
    bad = json.loads((out / "day-2.json").read_text())
    assert bad["status"] == "failed" and bad["source"] == f"{src}:2"
    assert bad["error"]["type"].endswith("/malformed-json")
    assert f"{src}:2" in bad["error"]["detail"] and "column" in bad["error"]["detail"]
    assert bad["error"]["errors"][0]["loc"] == [f"{src}:2"]
    # Fixed in place, the line runs on resume; the others are not run again.
    _jsonl(src, [OPT, OPT, OPT])
    assert main(argv) == 0
    again = json.loads(capsys.readouterr().out)
    assert (again["ran"], again["skipped"]) == (1, 2)


@pytest.mark.parametrize(
    "make",
    [
        lambda d: [str(d)],  # an empty folder
        lambda d: [str(_jsonl(d / "e.jsonl", ["", "  "]))],  # blank lines only
        lambda d: [str(_write(d / "e.json", []))],  # an empty array
    ],
)
def test_empty_input_is_unusable(tmp_path: Path, make) -> None:
    with pytest.raises(BatchInputError) as exc:
        load_jobs(make(tmp_path))
    assert exc.value.body["title"] == "Nothing to run"


def test_output_folder_is_never_read_as_input(tmp_path: Path) -> None:
    _write(tmp_path / "out" / "x.json", OPT)
    with pytest.raises(BatchInputError) as exc:
        load_jobs([str(tmp_path / "out")], out_dir=tmp_path / "out")
    assert "output folder" in exc.value.body["errors"][0]["msg"]


def test_derived_ids_are_safe_file_names() -> None:
    assert derived_id("day 1 (copy)") == "day_1__copy_"
    assert derived_id(".hidden", 3) == "_hidden-3"
    assert derived_id("é" * 200, 12345).endswith("-12345")
    assert len(derived_id("x" * 300, 12345)) == 128
    for stem in ["..", "a/b", "ok", "x" * 300]:
        assert id_problem(derived_id(stem, 1)) is None


@pytest.mark.parametrize("bad", ["", "a/b", "..", ".x", "summary", "a b", "x" * 129, 3, None])
def test_unsafe_ids_are_named(bad: object) -> None:
    assert id_problem(bad) is not None


# ------------------------------------------------------------------ command line, exit 2


def test_cli_duplicate_ids_exit_2_before_anything_runs(tmp_path: Path, capsys) -> None:
    _jsonl(tmp_path / "in.jsonl", [{**OPT, "id": "a"}, {**OPT, "id": "a"}])
    out = tmp_path / "out"
    code = main(["batch", str(tmp_path / "in.jsonl"), "--out", str(out), "--workers", "1"])
    assert code == 2
    body = json.loads(capsys.readouterr().err)
    assert body["errors"][0]["type"] == "duplicate_id"
    assert not out.exists()  # nothing ran, nothing was written


def test_cli_empty_input_exit_2(tmp_path: Path, capsys) -> None:
    (tmp_path / "in").mkdir()
    assert main(["batch", str(tmp_path / "in"), "--out", str(tmp_path / "out")]) == 2
    assert json.loads(capsys.readouterr().err)["title"] == "Nothing to run"


@pytest.mark.parametrize(
    "argv",
    [
        ["--workers", "0"],
        ["--executor", "threads"],
        ["--executor", "process", "--scheduler", "tcp://127.0.0.1:1"],
    ],
)
def test_cli_bad_options_exit_2(tmp_path: Path, capsys, argv: list[str]) -> None:
    _write(tmp_path / "a.json", OPT)
    with pytest.raises(SystemExit) as stop:
        code = main(["batch", str(tmp_path / "a.json"), "--out", str(tmp_path / "o"), *argv])
        raise SystemExit(code)
    assert stop.value.code == 2
    err = capsys.readouterr().err
    problem_json = err[re.search(r"^\{", err, re.M).start():]  # after argparse's usage line
    assert json.loads(problem_json)["status"] == 400
    assert not (tmp_path / "o").exists()


def test_cli_unreachable_scheduler_exit_2(tmp_path: Path, capsys, monkeypatch) -> None:
    _write(tmp_path / "a.json", OPT)
    monkeypatch.setattr("app.jobs.executors.DaskExecutor.__init__.__defaults__",
                        (None, None, 2, 0.5))
    code = main(["batch", str(tmp_path / "a.json"), "--out", str(tmp_path / "o"),
                 "--scheduler", "tcp://127.0.0.1:9"])
    assert code == 2
    assert json.loads(capsys.readouterr().err)["title"] == "Dask scheduler unreachable"


@pytest.mark.parametrize("job_id", ["a", "x" * 128, "x" * 129, "a b", "é", "day-1:7", "", "a/b"])
def test_batch_ids_follow_the_envelope_rule(job_id: str) -> None:
    from pydantic import ValidationError

    from app.schemas.jobs import JobEnvelope

    try:
        JobEnvelope.model_validate({"id": job_id, "kind": "optimum", "request": {}})
        envelope_ok = True
    except ValidationError:
        envelope_ok = False
    assert (id_problem(job_id) is None) == envelope_ok
    assert id_problem(derived_id(job_id or "x", 7)) is None  # derived ids always pass


def test_generated_ids_never_clash_with_a_users_id_and_broken_lines_are_named(
    tmp_path: Path,
) -> None:
    # Line 3 is broken; line 1 is the user's own "day-3". The broken line keeps its own job
    # (a generated id that clashes with nothing) and is reported as broken JSON.
    src = _jsonl(tmp_path / "day.jsonl", [{"id": "day-3", **OPT}, OPT,
                                          '{"kind": "optimum", "request": {'])  # fmt: skip
    jobs = load_jobs([str(src)])
    ids = [j.id for j in jobs]
    assert len(set(ids)) == 3 and ids[0] == "day-3" and ids[1] == "day-2"
    broken = jobs[2]
    assert broken.id != "day-3" and broken.id.startswith("day-3")
    assert broken.error is not None and "malformed JSON" in broken.error["detail"]
    # When the run is refused for another reason, the broken line is still named.
    other = _jsonl(tmp_path / "more.jsonl", [{"id": "day-3", **OPT}, {"id": "day-2", **OPT}])
    with pytest.raises(BatchInputError) as exc:
        load_jobs([str(src), str(other)])
    errors = {(e["type"], e["loc"][0]) for e in exc.value.body["errors"]}
    # Only the user's own duplicate is a duplicate; the generated day-2 moved out of the way.
    assert ("duplicate_id", f"{other}:1") in errors
    assert ("duplicate_id", f"{other}:2") not in errors
    assert ("malformed_json", f"{src}:3") in errors


def test_result_files_honour_the_umask(tmp_path: Path) -> None:
    import os

    from app.jobs.batch import write_json_atomic

    old = os.umask(0o022)
    try:
        write_json_atomic(tmp_path / "a.json", {"x": 1})
        os.umask(0o077)
        write_json_atomic(tmp_path / "b.json", {"x": 2})
    finally:
        os.umask(old)
    assert (tmp_path / "a.json").stat().st_mode & 0o777 == 0o644
    assert (tmp_path / "b.json").stat().st_mode & 0o777 == 0o600
    assert json.loads((tmp_path / "a.json").read_text()) == {"x": 1}
