"""Batch runs: 50 mixed jobs, statuses and exit codes, resume, atomic writes, both executors."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

from app.cli.main import main
from app.jobs.batch import exit_code, load_jobs, read_result, run_batch, write_json_atomic
from app.jobs.executors import ProcessExecutor
from tests.app.checks import approx_json

# Until routing lands, plan jobs fail inside run_job (an import error) and are expected to.
HAVE_PLAN = importlib.util.find_spec("app.services.plan") is not None
VOLATILE = {"duration_s", "started_at", "finished_at", "worker", "run_id", "executor",
            "attempts", "worker_deaths"}


def plan_request(n: int, seed: int) -> dict:
    deliveries = [
        {"id": f"p{k}", "x_m": 300.0 + 97.0 * ((seed * 7 + k * 13) % 23),
         "y_m": -800.0 + 131.0 * ((seed * 5 + k * 11) % 17), "payload_kg": 0.3 + 0.2 * (k % 4)}
        for k in range(n)
    ]
    return {
        "depot": {"id": "hub", "x_m": 0, "y_m": 0},
        "deliveries": deliveries,
        "fleet": [{"drone": "octo-16", "count": 2}],
        "objective": "energy",
        # Three deliveries solve in milliseconds; the limit is roomy so that a loaded machine
        # never turns a proof into "feasible" in one executor and not the other.
        "solver": {"method": "auto", "time_limit_s": 10},
    }


def mixed_jobs() -> tuple[list[dict], dict[str, str]]:
    """50 envelopes (optimum, range, mission, plan; one malformed, one infeasible) and the
    status each must end with."""
    drones = ["m100", "alta8", "octo-16"]
    envs: list[dict] = []
    for i in range(12):
        req = {"drone": drones[i % 3], "payload_kg": round(0.1 * (i % 6), 2)}
        envs.append({"id": f"opt-{i}", "kind": "optimum", "request": req})
        envs.append({"id": f"rng-{i}", "kind": "range", "request": req})
        envs.append({"id": f"mis-{i}", "kind": "mission",
                     "request": {**req, "distance_m": 500.0 + 250.0 * i}})
        envs.append({"id": f"plan-{i}", "kind": "plan", "request": plan_request(3, i)})
    envs.append({"id": "malformed", "request": {"drone": "m100", "payload_kg": 0.5}})
    envs.append({"id": "infeasible", "kind": "optimum",
                 "request": {"drone": "m100", "payload_kg": 50.0}})
    expected = {e["id"]: "succeeded" for e in envs}
    expected["malformed"] = expected["infeasible"] = "failed"
    if not HAVE_PLAN:
        expected.update({e["id"]: "failed" for e in envs if e["kind"] == "plan"})
    return envs, expected


def write_inputs(folder: Path, envs: list[dict]) -> Path:
    """Half as single files in a folder, half as JSON Lines (ids kept explicit)."""
    folder.mkdir(parents=True)
    half = len(envs) // 2
    for env in envs[:half]:
        (folder / f"{env['id']}.json").write_text(json.dumps(env), encoding="utf-8")
    lines = "\n".join(json.dumps(e) for e in envs[half:]) + "\n"
    (folder / "rest.jsonl").write_text(lines, encoding="utf-8")
    return folder


def outputs(out: Path) -> dict[str, dict]:
    """Every result file, parsed (fails the test if one does not parse)."""
    return {
        p.stem: json.loads(p.read_text(encoding="utf-8"))
        for p in out.glob("*.json")
        if p.name != "summary.json"
    }


def stable(record: dict) -> dict:
    return {k: v for k, v in record.items() if k not in VOLATILE}


@pytest.fixture(scope="module")
def process_pool():
    with ProcessExecutor(2) as ex:
        yield ex


@pytest.fixture(scope="module")
def mixed_run(tmp_path_factory, process_pool):
    """The 50 mixed jobs run once on the process pool; several tests read the result."""
    envs, expected = mixed_jobs()
    base = tmp_path_factory.mktemp("mixed")
    inputs = write_inputs(base / "in", envs)
    summary = run_batch(load_jobs([str(inputs)]), base / "out", process_pool, progress=False)
    return base, envs, expected, summary


def test_mixed_statuses_and_exit_code(mixed_run) -> None:
    base, _envs, expected, summary = mixed_run
    results = outputs(base / "out")
    assert {k: r["status"] for k, r in results.items()} == expected
    n_failed = sum(s == "failed" for s in expected.values())
    assert summary["counts"] == {"succeeded": 50 - n_failed, "failed": n_failed, "pending": 0}
    assert summary["ran"] == 50 and summary["skipped"] == 0 and summary["finished"]
    assert exit_code(summary) == 1
    assert {f["id"] for f in summary["failures"]} == {
        k for k, s in expected.items() if s == "failed"
    }
    assert json.loads((base / "out" / "summary.json").read_text()) == summary


def test_mixed_results_carry_their_problem_and_provenance(mixed_run) -> None:
    base, _, _, summary = mixed_run
    results = outputs(base / "out")
    malformed = results["malformed"]["error"]
    assert malformed["status"] == 422 and malformed["errors"][0]["loc"] == ["kind"]
    assert results["infeasible"]["error"]["errors"][0]["loc"] == ["request", "payload_kg"]
    opt = results["opt-1"]
    assert opt["result"]["speed_mps"] > 0 and opt["kind"] == "optimum"
    assert opt["run_id"] == summary["run_id"] and opt["attempts"] == 1
    assert opt["source"].endswith("opt-1.json") and len(opt["input_sha256"]) == 64
    assert results["plan-11"]["source"].endswith("rest.jsonl:23")
    assert not list((base / "out").glob(".*.tmp"))  # no temporary left behind


@pytest.mark.skipif(not HAVE_PLAN, reason="routing (app.services.plan) not merged yet")
def test_summary_totals_plan_energy(mixed_run) -> None:
    base, _, _, summary = mixed_run
    results = outputs(base / "out")
    plans = [r["result"] for r in results.values() if r["kind"] == "plan"]
    assert summary["plans"]["succeeded"] == len(plans) == 12
    assert summary["total_energy_j"] == pytest.approx(sum(p["total_energy_j"] for p in plans))
    assert summary["total_energy_j"] > 0


def test_all_succeeded_exits_0_and_rerun_skips_everything(tmp_path: Path, capsys) -> None:
    lines = [json.dumps({"kind": "optimum", "request": {"drone": "m100", "payload_kg": p}})
             for p in (0.0, 0.2, 0.4)]
    (tmp_path / "j.jsonl").write_text("\n".join(lines) + "\n")
    argv = ["batch", str(tmp_path / "j.jsonl"), "--out", str(tmp_path / "o"), "--workers", "1"]
    assert main(argv) == 0
    first = json.loads(capsys.readouterr().out)
    assert (first["ran"], first["counts"]["succeeded"]) == (3, 3)
    before = {p.name: p.read_bytes() for p in (tmp_path / "o").glob("j-*.json")}
    assert main(argv) == 0
    second = json.loads(capsys.readouterr().out)
    assert (second["ran"], second["skipped"], second["counts"]["succeeded"]) == (0, 3, 3)
    assert {p.name: p.read_bytes() for p in (tmp_path / "o").glob("j-*.json")} == before


def test_resume_reruns_missing_edited_and_with_flag_failed(tmp_path: Path, process_pool) -> None:
    envs = [{"id": f"o{i}", "kind": "optimum", "request": {"drone": "m100", "payload_kg": 0.1 * i}}
            for i in range(4)]
    envs.append({"id": "bad", "kind": "optimum", "request": {"drone": "nope", "payload_kg": 1}})
    src = tmp_path / "in.jsonl"
    src.write_text("\n".join(json.dumps(e) for e in envs) + "\n")
    out = tmp_path / "out"
    first = run_batch(load_jobs([str(src)]), out, process_pool, progress=False)
    assert first["counts"] == {"succeeded": 4, "failed": 1, "pending": 0}

    (out / "o0.json").unlink()  # lost
    (out / "o1.json").write_text('{"id": "o1", "stat')  # torn by hand: not a final result
    envs[2]["request"]["payload_kg"] = 0.9  # edited after its run
    src.write_text("\n".join(json.dumps(e) for e in envs) + "\n")
    second = run_batch(load_jobs([str(src)]), out, process_pool, progress=False)
    assert (second["ran"], second["skipped"]) == (3, 2)
    ran_again = {k for k, r in outputs(out).items() if r["run_id"] == second["run_id"]}
    assert ran_again == {"o0", "o1", "o2"}
    # o2 now carries 0.9 kg, more than o3's 0.3 kg: its result is of the edited envelope.
    assert mass(out, "o2") == pytest.approx(mass(out, "o3") + 0.6)

    third = run_batch(load_jobs([str(src)]), out, process_pool, progress=False,
                      retry_failed=True)
    assert (third["ran"], third["skipped"]) == (1, 4)
    assert read_result(out, "bad")["run_id"] == third["run_id"]


def mass(out: Path, job_id: str) -> float:
    return read_result(out, job_id)["result"]["total_mass_kg"]


def test_atomic_write_keeps_the_old_file_when_writing_fails(tmp_path: Path) -> None:
    target = tmp_path / "x.json"
    write_json_atomic(target, {"status": "succeeded", "v": 1})
    with pytest.raises(ValueError):
        write_json_atomic(target, {"v": float("nan")})  # refused before the rename
    assert json.loads(target.read_text()) == {"status": "succeeded", "v": 1}
    assert [p.name for p in tmp_path.iterdir()] == ["x.json"]


def test_plain_progress_lines_when_not_a_terminal(tmp_path: Path, process_pool) -> None:
    import io

    src = tmp_path / "in.jsonl"
    src.write_text("\n".join(
        json.dumps({"kind": "range", "request": {"drone": "alta8", "payload_kg": 0.1 * i}})
        for i in range(6)) + "\n")
    stream = io.StringIO()
    run_batch(load_jobs([str(src)]), tmp_path / "out", process_pool, progress_stream=stream,
              progress_interval=1e-6)
    lines = stream.getvalue().splitlines()
    assert lines and lines[-1].startswith("batch: 6/6 jobs (0 failed)")
    assert all("jobs/s" in line and "ETA" in line for line in lines)
    assert "\r" not in stream.getvalue()  # no bar redraws in a log


def test_progress_bar_with_rate_and_eta_on_a_terminal() -> None:
    import io

    from app.jobs.batch import Progress

    class Tty(io.StringIO):
        def isatty(self) -> bool:
            return True

    stream = Tty()
    bar = Progress(4, stream)
    for status in ("succeeded", "failed", "succeeded", "succeeded"):
        bar.update(status)
    bar.close()
    text = stream.getvalue()
    assert "4/4" in text and "job/s" in text and "failed=1" in text
    assert "\r" in text  # redrawn in place, not one line per job


# ------------------------------------------------------------------ worker loss


def test_a_job_whose_worker_dies_fails_alone(tmp_path: Path) -> None:
    from executor_stubs import stub_job

    envs = [{"id": f"ok-{i}", "kind": "optimum", "request": {}} for i in range(4)]
    envs.insert(2, {"id": "doomed", "kind": "optimum", "request": {"die": True}})
    src = tmp_path / "in.jsonl"
    src.write_text("\n".join(json.dumps(e) for e in envs) + "\n")
    with ProcessExecutor(2, retries=1, target=stub_job) as ex:
        summary = run_batch(load_jobs([str(src)]), tmp_path / "out", ex, progress=False)
    results = outputs(tmp_path / "out")
    doomed = results.pop("doomed")
    assert doomed["error"]["type"].endswith("/worker-lost")
    assert (doomed["attempts"], doomed["worker_deaths"]) == (2, 2)  # retried once, then failed
    assert {r["status"] for r in results.values()} == {"succeeded"}
    assert all(r["worker_deaths"] == 0 for r in results.values())
    assert summary["counts"] == {"succeeded": 4, "failed": 1, "pending": 0}


def test_batch_jobs_have_hard_time_limits(tmp_path: Path) -> None:
    from executor_stubs import stub_job

    from app.jobs.executors import JobLimits

    envs = [{"id": "stuck", "kind": "optimum", "request": {"spin": True}},
            {"id": "fine", "kind": "optimum", "request": {}}]
    src = tmp_path / "in.jsonl"
    src.write_text("\n".join(json.dumps(e) for e in envs) + "\n")
    limits = JobLimits(max_time_limit_s=600.0, energy_time_limit_s=0.5, grace_s=0.0)
    with ProcessExecutor(1, retries=0, target=stub_job) as ex:
        summary = run_batch(load_jobs([str(src)]), tmp_path / "out", ex, progress=False,
                            limits=limits)
        after = ex.submit({"kind": "optimum", "request": {}}).result(timeout=60)
    results = outputs(tmp_path / "out")
    stuck = results["stuck"]
    assert stuck["status"] == "failed" and stuck["outcome"] == "timeout"
    assert stuck["error"]["status"] == 504 and "0.5 s" in stuck["error"]["detail"]
    assert results["fine"]["status"] == "succeeded"  # ran after the stuck one was killed
    assert summary["counts"] == {"succeeded": 1, "failed": 1, "pending": 0}
    assert after["status"] == "succeeded"


def test_batch_caps_a_plan_time_limit(tmp_path: Path) -> None:
    from executor_stubs import stub_job

    from app.jobs.executors import JobLimits

    env = {"id": "long", "kind": "plan",
           "request": {"echo_request": True, "solver": {"time_limit_s": 900}}}
    src = tmp_path / "one.json"
    src.write_text(json.dumps(env))
    with ProcessExecutor(1, target=stub_job) as ex:
        run_batch(load_jobs([str(src)]), tmp_path / "out", ex, progress=False,
                  limits=JobLimits(max_time_limit_s=20.0, energy_time_limit_s=5.0, grace_s=1.0))
    # The stub answers what it was given: the line's text and the cap the worker applies
    # once it has validated it (test_a_raw_job_is_capped_once_validated), and the result
    # file still belongs to the envelope as written (its digest).
    record = read_result(tmp_path / "out", "long")
    assert record["status"] == "succeeded"
    assert record["result"]["request"]["solver"]["time_limit_s"] == 900
    assert record["result"]["max_time_limit_s"] == 20.0
    assert record["input_sha256"] == load_jobs([str(src)])[0].digest


def test_a_raw_job_is_capped_once_validated() -> None:
    from app.jobs.parsed import RawJob
    from app.jobs.runner import _validated
    from tests.app.factories import plan_body

    body = plan_body(3, 1.0)
    body["solver"] = {"time_limit_s": 900}
    line = json.dumps({"kind": "plan", "request": body})
    job = _validated(RawJob(line, id="long", max_time_limit_s=20.0))
    assert (job.id, job.kind) == ("long", "plan")
    assert job.request.solver.time_limit_s == 20.0
    stored = _validated(RawJob(json.dumps(body), kind="plan", id="s", max_time_limit_s=1e4))
    assert stored.request.solver.time_limit_s == 900


# ------------------------------------------------------------------ Dask


@pytest.fixture(scope="module")
def dask_scheduler():
    """One LocalCluster (2 workers, 127.0.0.1 only) for the module's Dask tests."""
    import logging
    import warnings

    from distributed import LocalCluster

    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Port .* is already in use")
        cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                               host="127.0.0.1", dashboard_address=None,
                               silence_logs=logging.ERROR)
    try:
        yield cluster.scheduler_address
    finally:
        cluster.close()


def comparable(record: dict) -> dict:
    """A result without what legitimately differs between runs (timings, where, which run)."""
    out = stable(record)
    if isinstance(out.get("result"), dict):
        out["result"] = {k: v for k, v in out["result"].items() if k != "runtime_s"}
    return out


def test_dask_gives_the_same_results_as_the_process_pool(mixed_run, dask_scheduler) -> None:
    from app.jobs.executors import DaskExecutor

    base, _envs, expected, process_summary = mixed_run
    with DaskExecutor(scheduler=dask_scheduler) as ex:
        summary = run_batch(load_jobs([str(base / "in")]), base / "dask-out", ex, progress=False)
    by_dask, by_pool = outputs(base / "dask-out"), outputs(base / "out")
    assert {k: r["status"] for k, r in by_dask.items()} == expected
    # The same answers, floats to rounding (another process may sum in another order).
    assert {k: comparable(r) for k, r in by_dask.items()} == {
        k: approx_json(comparable(r)) for k, r in by_pool.items()
    }
    assert all(r["executor"] == "dask" for r in by_dask.values())
    assert summary["counts"] == process_summary["counts"]
    assert summary["executor"] == {"kind": "dask", "workers": 2, "scheduler": dask_scheduler}
    assert summary["total_energy_j"] == pytest.approx(process_summary["total_energy_j"])
    assert exit_code(summary) == exit_code(process_summary) == 1


def test_cli_uses_the_cluster_named_by_the_environment(tmp_path: Path, dask_scheduler, capsys,
                                                        monkeypatch) -> None:
    monkeypatch.setenv("DRONEROUTE_DASK_SCHEDULER", dask_scheduler)
    src = tmp_path / "a.json"
    src.write_text(json.dumps({"kind": "mission", "request": {
        "drone": "alta8", "payload_kg": 1.0, "distance_m": 2000.0}}))
    assert main(["batch", str(src), "--out", str(tmp_path / "o"), "--quiet"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["executor"]["kind"] == "dask"
    assert summary["executor"]["scheduler"] == dask_scheduler
    assert read_result(tmp_path / "o", "a")["result"]["energy_j"] > 0
    # --executor process wins over the environment.
    assert main(["batch", str(src), "--out", str(tmp_path / "p"), "--quiet",
                 "--executor", "process", "--workers", "1"]) == 0
    assert json.loads(capsys.readouterr().out)["executor"]["kind"] == "process"


def test_dask_resolves_the_same_envelope_twice_and_cancels_by_id(dask_scheduler) -> None:
    from app.jobs.executors import DaskExecutor

    opt = {"id": "same", "kind": "optimum", "request": {"drone": "m100", "payload_kg": 0.1}}
    with DaskExecutor(scheduler=dask_scheduler) as ex:
        handles = [ex.submit(opt, 60.0) for _ in range(4)]
        assert [h.result(timeout=60)["status"] for h in handles] == ["succeeded"] * 4
        assert not ex.cancel("same")  # all finished: nothing left to cancel


def test_dask_reruns_jobs_of_a_killed_worker(dask_scheduler) -> None:
    import os
    import signal

    from app.jobs.executors import DaskExecutor

    with DaskExecutor(scheduler=dask_scheduler) as ex:
        futs = [ex.submit({"id": f"p{i}", "kind": "plan", "request": plan_request(10, i)})
                for i in range(6)]
        futs[0].result(timeout=60)
        pids = ex._client.run(os.getpid)
        os.kill(next(iter(pids.values())), signal.SIGKILL)  # the nanny starts a new one
        results = [f.result(timeout=120) for f in futs]
    assert [r["status"] for r in results] == ["succeeded"] * 6
    assert [r["id"] for r in results] == [f"p{i}" for i in range(6)]


@pytest.mark.slow
def test_cli_dask_local_cluster(tmp_path: Path, capsys) -> None:
    lines = [json.dumps({"kind": "range", "request": {"drone": "m100", "payload_kg": p}})
             for p in (0.0, 0.5, 9.0)]  # 9 kg is above the M100's limit
    (tmp_path / "r.jsonl").write_text("\n".join(lines) + "\n")
    code = main(["batch", str(tmp_path / "r.jsonl"), "--out", str(tmp_path / "o"),
                 "--executor", "dask", "--workers", "1", "--quiet"])
    assert code == 1
    summary = json.loads(capsys.readouterr().out)
    assert summary["executor"]["kind"] == "dask" and summary["executor"]["workers"] == 1
    assert summary["counts"] == {"succeeded": 2, "failed": 1, "pending": 0}
    assert summary["failures"][0]["id"] == "r-3"


# ------------------------------------------------------------------ SIGKILL and resume


@pytest.mark.slow
def test_killed_run_resumes_with_every_job_done_exactly_once(tmp_path: Path) -> None:
    import os
    import signal
    import subprocess
    import sys
    import time

    envs = []
    for i in range(30):
        envs.append({"id": f"plan-{i}", "kind": "plan", "request": plan_request(10, i)})
        envs += [{"id": f"opt-{i}-{k}", "kind": "optimum",
                  "request": {"drone": "octo-16", "payload_kg": 0.25 * k}} for k in range(4)]
    envs.append({"id": "broken", "kind": "optimum", "request": {"drone": "m100"}})
    src = tmp_path / "jobs.jsonl"
    src.write_text("\n".join(json.dumps(e) for e in envs) + "\n")
    out = tmp_path / "out"
    argv = [sys.executable, "-m", "app.cli.main", "batch", str(src), "--out", str(out),
            "--workers", "2", "--progress-interval", "0.5"]

    # Run 1: killed (with its workers: the whole process group) once some results exist.
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    deadline = time.monotonic() + 60
    while len(list(out.glob("plan-*.json"))) < 8 and time.monotonic() < deadline:
        time.sleep(0.02)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL

    first = {p.name: p.read_bytes() for p in out.glob("*.json") if p.name != "summary.json"}
    parsed = {name: json.loads(data) for name, data in first.items()}  # every file parses
    assert 8 <= len(first) < len(envs), "the kill must land half-way"
    (run1,) = {r["run_id"] for r in parsed.values()}

    # Run 2: resumed, to the end.
    done = subprocess.run(argv, capture_output=True, text=True, timeout=120)
    assert done.returncode == 1, done.stderr  # "broken" failed, everything else succeeded
    summary = json.loads(done.stdout)
    results = outputs(out)
    assert set(results) == {e["id"] for e in envs}
    assert summary["skipped"] == len(first) and summary["ran"] == len(envs) - len(first)
    assert summary["counts"] == {"succeeded": len(envs) - 1, "failed": 1, "pending": 0}
    # Exactly once: run 1's results are untouched, run 2 did only the others.
    assert {p.name: p.read_bytes() for p in out.glob("*.json") if p.name in first} == first
    run2 = summary["run_id"]
    assert run2 != run1
    assert {k for k, r in results.items() if r["run_id"] == run2} == (
        {e["id"] for e in envs} - {Path(n).stem for n in first}
    )
    assert {r["run_id"] for r in results.values()} == {run1, run2}
    assert not list(out.glob(".*.tmp"))  # a killed run's temporaries are cleaned up
    assert json.loads((out / "summary.json").read_text())["finished"] is True


@pytest.mark.slow
def test_sigterm_stops_cleanly_and_the_summary_says_so(tmp_path: Path) -> None:
    import signal
    import subprocess
    import sys
    import time

    envs = [{"id": f"plan-{i}", "kind": "plan", "request": plan_request(10, i)}
            for i in range(20)]
    src = tmp_path / "jobs.jsonl"
    src.write_text("\n".join(json.dumps(e) for e in envs) + "\n")
    out = tmp_path / "out"
    argv = [sys.executable, "-m", "app.cli.main", "batch", str(src), "--out", str(out),
            "--workers", "1", "--quiet"]
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while len(list(out.glob("plan-*.json"))) < 3 and time.monotonic() < deadline:
        time.sleep(0.02)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "resume" in err
    summary = json.loads((out / "summary.json").read_text())
    done = len(outputs(out))
    assert summary["finished"] is False
    counts = summary["counts"]
    assert counts["succeeded"] == done and counts["pending"] == len(envs) - done
    assert 3 <= done < len(envs)
    resumed = subprocess.run(argv, capture_output=True, text=True, timeout=120)
    assert resumed.returncode == 0, resumed.stderr
    assert json.loads(resumed.stdout)["skipped"] == done and len(outputs(out)) == len(envs)
