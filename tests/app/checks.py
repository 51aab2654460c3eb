"""Checks shared by the app's tests: GeoJSON per RFC 7946, JSON compared with float tolerance."""

from __future__ import annotations

import math

import pytest


def _position_errors(pos: object, where: str, geo: bool) -> list[str]:
    if not isinstance(pos, list) or len(pos) not in (2, 3):
        return [f"{where}: a position is an array of 2 or 3 numbers, got {pos!r}"]
    if not all(isinstance(v, int | float) and math.isfinite(v) for v in pos):
        return [f"{where}: non-finite or non-number coordinate {pos!r}"]
    if geo and not (-180 <= pos[0] <= 180 and -90 <= pos[1] <= 90):
        return [f"{where}: [lon, lat] out of range {pos!r}"]
    return []


def rfc7946_errors(doc: object, geo: bool = True) -> list[str]:
    """Structural errors of a FeatureCollection by RFC 7946 §3 (the parts a plan uses)."""
    errors: list[str] = []
    if not isinstance(doc, dict) or doc.get("type") != "FeatureCollection":
        return ["top level: type must be FeatureCollection"]
    if not isinstance(doc.get("features"), list):
        return ["top level: features must be an array"]
    # §7.1: a FeatureCollection never carries the members of a geometry or a Feature.
    for member in ("coordinates", "geometries", "geometry", "properties"):
        if member in doc:
            errors.append(f"top level: a FeatureCollection must not have {member!r} (§7.1)")
    if "bbox" in doc:
        box = doc["bbox"]
        if not (isinstance(box, list) and len(box) == 4 and box[0] <= box[2] and box[1] <= box[3]):
            errors.append(f"bbox must be [west, south, east, north], got {box!r}")
    for i, f in enumerate(doc["features"]):
        where = f"features[{i}]"
        if not isinstance(f, dict) or f.get("type") != "Feature":
            errors.append(f"{where}: type must be Feature")
            continue
        if "geometry" not in f or "properties" not in f:
            errors.append(f"{where}: a Feature has geometry and properties members")
            continue
        if f["properties"] is not None and not isinstance(f["properties"], dict):
            errors.append(f"{where}: properties must be an object or null")
        g = f["geometry"]
        if g is None:
            continue
        kind, coords = g.get("type"), g.get("coordinates")
        if kind == "Point":
            errors += _position_errors(coords, where, geo)
        elif kind == "LineString":
            if not isinstance(coords, list) or len(coords) < 2:
                errors.append(f"{where}: a LineString has two or more positions")
                continue
            for j, pos in enumerate(coords):
                errors += _position_errors(pos, f"{where}[{j}]", geo)
        elif kind == "Polygon":
            for j, ring in enumerate(coords if isinstance(coords, list) else [None]):
                if not isinstance(ring, list) or len(ring) < 4 or ring[0] != ring[-1]:
                    errors.append(f"{where}[{j}]: a linear ring is closed, 4 or more positions")
                    continue
                for pos in ring:
                    errors += _position_errors(pos, f"{where}[{j}]", geo)
        else:
            errors.append(f"{where}: unexpected geometry type {kind!r}")
    return errors


def approx_json(value: object, rel: float = 1e-9) -> object:
    """``value`` with every float compared to rel ``rel`` (``==`` still checks the rest)."""
    if isinstance(value, dict):
        return {k: approx_json(v, rel) for k, v in value.items()}
    if isinstance(value, list):
        return [approx_json(v, rel) for v in value]
    if isinstance(value, float):
        return pytest.approx(value, rel=rel)
    return value
