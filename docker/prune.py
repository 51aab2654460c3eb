"""Shrink the image's virtualenv to what the service runs (issue 18: the image ≤ 700 MB).

Run by docker/Dockerfile's build stage, after the wheel is installed, as
``/opt/droneroute/bin/python docker/prune.py SITE_PACKAGES EXAMPLES_DIR``:

1. ``--exercise`` (a child process) imports what the service imports at run time: the
   workers' warm-up (routing, OR-Tools, numba, the presets' optima), the app with its
   routes, uvicorn's HTTP and loop implementations, the PostgreSQL driver, the Dask
   executor, and every example request run through the use-case registry; it prints the
   files of the modules it loaded.
2. The compiled bytecode (``__pycache__/*.pyc``) of every other third-party module is
   deleted (about 100 MB is bytecode, most of it of modules the service never imports:
   scipy's and pandas' many parts, numba's CUDA target...). Nothing breaks: a module
   without bytecode compiles in memory when first imported, a few milliseconds. droneroute's
   own packages keep all theirs.
3. The exercise runs again on the pruned tree: the build fails here if anything it needs
   is gone.

The maps extra (matplotlib, folium and theirs) is uninstalled by the Dockerfile before
this runs; the exercise proves the service does without.
"""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

OWN = ("energy", "routing", "app")


def exercise(examples: Path) -> list[str]:
    """Import and run what the service does; return the source files of loaded modules."""
    from app.jobs.runner import warm_up

    warm_up()
    import sqlalchemy
    import uvicorn

    from app.api.http_protocol import LimitedHttpProtocol
    from app.jobs.executors import dask  # noqa: F401  (the Dask path: DRONEROUTE_DASK_SCHEDULER)
    from app.main import create_app
    from app.render import geojson  # noqa: F401  (?format=geojson)
    from app.services import registry
    from app.settings import Settings

    app = create_app(Settings(_env_file=None))
    app.openapi()
    uvicorn.Config(app, http=LimitedHttpProtocol, loop="auto", ws="auto").load()
    sqlalchemy.create_engine("postgresql+psycopg://droneroute@localhost/droneroute")
    import distributed  # noqa: F401

    for path in sorted(examples.glob("*.json")):
        kind = path.stem.split("_")[0]
        if kind in registry.KINDS:
            registry.run(kind, json.loads(path.read_text(encoding="utf-8")))
    return sorted(
        m.__file__ for m in list(sys.modules.values())
        if getattr(m, "__file__", None) and m.__file__.endswith(".py")
    )


def main(site: Path, examples: Path) -> int:
    run = [sys.executable, __file__, "--exercise", str(examples)]
    loaded = json.loads(subprocess.run(run, check=True, capture_output=True,
                                       text=True).stdout.splitlines()[-1])
    keep = {Path(importlib.util.cache_from_source(f)) for f in loaded}
    removed = 0
    for pyc in site.rglob("__pycache__/*.pyc"):
        top = pyc.relative_to(site).parts[0]
        if top in OWN or pyc in keep:
            continue
        removed += pyc.stat().st_size
        pyc.unlink()
    print(f"prune: removed {removed / 1e6:.0f} MB of bytecode the service never imports",
          file=sys.stderr)
    subprocess.run(run, check=True, stdout=subprocess.DEVNULL)  # still runs, pruned
    return 0


if __name__ == "__main__":
    if sys.argv[1] == "--exercise":
        print(json.dumps(exercise(Path(sys.argv[2]))))
    else:
        sys.exit(main(Path(sys.argv[1]), Path(sys.argv[2])))
