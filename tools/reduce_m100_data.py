"""Rebuild ``validation/data/m100/cruise_flights_268-277.csv`` from the raw data file.

The raw file is ``cruise_flights_268-277.csv`` of Rodrigues et al. (2021), as cleaned by its
first author (see ``validation/data/m100/README.md``). This keeps the columns the
validation reads and rounds them to what the sensors resolve, so the repository copy stays
small. The ``twist_linear_*`` velocities are kept as recorded, in the body frame; the
validation rotates them into east-north-up by the attitude quaternion when it loads them
(``validation.attitude.body_to_enu``), so the quaternion's four parts are kept at full
resolution beside them::

    python tools/reduce_m100_data.py RAW.csv validation/data/m100/cruise_flights_268-277.csv
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

# Column → decimals kept (None: copied as text). The quaternion's four parts are all kept:
# the attitude (tilt) needs x and y, the heading z and w, and the body-frame twist
# velocities need all four to be rotated into east-north-up.
COLUMNS: dict[str, int | None] = {
    "time": 3,
    "wind_speed": 3,
    "wind_angle": 1,
    "position_x": 8,
    "position_y": 8,
    "position_z": 3,
    "orientation_x": 5,
    "orientation_y": 5,
    "orientation_z": 5,
    "orientation_w": 5,
    "twist_linear_x": 4,
    "twist_linear_y": 4,
    "twist_linear_z": 4,
    "y": 3,
    "payload": None,
    "flight": None,
}


def _fmt(text: str, decimals: int | None) -> str:
    if decimals is None:
        return text
    # repr of the rounded float: the shortest text that reads back as that number.
    value = round(float(text), decimals)
    return repr(value).removesuffix(".0") if value == int(value) else repr(value)


def reduce_csv(raw: Path, out: Path) -> int:
    """Write the reduced copy of ``raw`` to ``out``; returns the number of data rows."""
    with raw.open(encoding="utf-8") as f, out.open("w", encoding="utf-8", newline="") as g:
        writer = csv.writer(g, lineterminator="\n")
        writer.writerow(COLUMNS)
        n = 0
        for row in csv.DictReader(f):
            writer.writerow([_fmt(row[k], d) for k, d in COLUMNS.items()])
            n += 1
    return n


def main() -> None:
    """Command line: ``reduce_m100_data.py RAW OUT``."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("raw", type=Path)
    p.add_argument("out", type=Path)
    args = p.parse_args()
    print(f"{reduce_csv(args.raw, args.out)} rows written to {args.out}")


if __name__ == "__main__":
    main()
