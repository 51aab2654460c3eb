"""``droneroute serve`` (HTTP service), ``droneroute worker`` (job workers only), ``openapi``."""

from __future__ import annotations

import argparse
import json
import os
import sys

from app.cli.common import guarded


def _serve(args: argparse.Namespace) -> int:
    from app.jobs.executors.process import start_fork_server

    # First of all: the workers' fork server imports the solver stack while this process
    # imports the web stack, on another core (issue 18: time to /readyz).
    start_fork_server()
    import uvicorn

    from app.telemetry.logs import configure_logging

    # The factory reads its settings from the environment: pass the flags on that way.
    if args.workers is not None:
        os.environ["DRONEROUTE_WORKERS"] = str(args.workers)
    from app.settings import get_settings

    get_settings.cache_clear()
    settings = get_settings()
    configure_logging(settings.log_level)
    try:
        from app.api.http_protocol import LimitedHttpProtocol
    except ImportError:  # no httptools (not CPython): uvicorn's own protocol, without them
        http: object = "auto"
        sys.stderr.write("serve: httptools missing; header and connection limits are off\n")
    else:
        LimitedHttpProtocol.configure(
            settings.max_header_bytes, settings.header_read_timeout_s, settings.max_connections
        )
        http = LimitedHttpProtocol
    uvicorn.run(
        "app.main:create_app",
        factory=True,
        host=args.host,
        port=args.port,
        log_config=None,
        access_log=False,
        timeout_graceful_shutdown=10,
        proxy_headers=False,
        # Header size cap, header timeout, connection cap, problem bodies for bad requests.
        http=http,
    )
    return 0


def _worker(args: argparse.Namespace) -> int:
    import asyncio

    from app.jobs.workers import run_standalone
    from app.settings import Settings
    from app.telemetry.logs import configure_logging

    settings = Settings()
    if args.workers is not None:
        settings = settings.model_copy(update={"workers": args.workers})
    configure_logging(settings.log_level)
    asyncio.run(run_standalone(settings))
    return 0


def openapi_document() -> dict:
    """The service's OpenAPI document, built from the app with default settings."""
    from app.main import create_app
    from app.settings import Settings

    # Built from defaults, not the environment, so the committed file is reproducible.
    return create_app(Settings(_env_file=None)).openapi()


def _openapi(args: argparse.Namespace) -> int:
    sys.stdout.write(json.dumps(openapi_document(), indent=2, sort_keys=True, ensure_ascii=False))
    sys.stdout.write("\n")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``serve`` and ``openapi`` to the command line."""
    p = sub.add_parser("serve", help="run the HTTP service (uvicorn)")
    p.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1)")
    p.add_argument("--port", type=int, default=8000, help="port (default 8000)")
    p.add_argument(
        "--workers", type=int, default=None, help="job worker processes (DRONEROUTE_WORKERS)"
    )
    p.set_defaults(handler=guarded(_serve))
    p = sub.add_parser(
        "worker", help="run only the job workers (for API replicas with RUN_WORKERS=false)"
    )
    p.add_argument("--workers", type=int, default=None, help="worker processes")
    p.set_defaults(handler=guarded(_worker))
    p = sub.add_parser("openapi", help="print the service's OpenAPI document (JSON)")
    p.set_defaults(handler=guarded(_openapi))
