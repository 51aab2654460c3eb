"""Places and airspace: the locations and no-fly zones plan, evaluate and mission share.

Moved out of :mod:`app.schemas.routes` (which re-exports them) so that the energy
endpoints' mission can take an origin, a destination and an airspace too (issue 20).
"""

from __future__ import annotations

from typing import Annotated, Any

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)
from pydantic_core import InitErrorDetails, PydanticCustomError

_REQ = ConfigDict(extra="forbid", allow_inf_nan=False)


def _located_error(loc: tuple[str | int, ...], kind: str, msg: str, value: Any) -> ValidationError:
    """A ValidationError whose single error sits at ``loc`` (so problem bodies name it)."""
    detail: InitErrorDetails = {
        "type": PydanticCustomError(kind, msg),
        "loc": loc,
        "input": value,
    }
    return ValidationError.from_exception_data("PlanRequest", [detail])


Latitude = Annotated[float, Field(ge=-90, le=90, description="Latitude (degrees, WGS84).")]
Longitude = Annotated[float, Field(ge=-180, le=180, description="Longitude (degrees, WGS84).")]
PlanarM = Annotated[float, Field(ge=-1e8, le=1e8, description="Planar coordinate (m).")]


class Location(BaseModel):
    """A place: ``{lat, lon}`` (great circle) or ``{x_m, y_m}`` (planar metres)."""

    model_config = _REQ

    id: str = Field(min_length=1, max_length=200, description="Unique id of the place.")
    lon: Longitude | None = None
    lat: Latitude | None = None
    x_m: PlanarM | None = None
    y_m: PlanarM | None = None

    @field_validator("lat", mode="wrap")
    @classmethod
    def _swapped(cls, value: Any, handler: Any, info: ValidationInfo) -> Any:
        # A latitude beyond ±90 whose longitude would make a valid latitude is nearly always
        # [lat, lon] given as [lon, lat]: say so, rather than only "at most 90". (A field
        # validator, not a model one, so the rest of the model keeps JSON's strict types;
        # lon is declared first so that it is known here.)
        try:
            return handler(value)
        except ValidationError:
            lon = info.data.get("lon")
            if isinstance(value, int | float) and isinstance(lon, int | float) and abs(
                value
            ) > 90 >= abs(lon):
                raise PydanticCustomError(
                    "swapped_lat_lon",
                    "lat {lat} is beyond ±90 while lon {lon} would be a latitude: lat and "
                    "lon look swapped (lat is the north-south degree)",
                    {"lat": value, "lon": lon},
                ) from None
            raise

    @model_validator(mode="after")
    def _one_kind(self) -> Location:
        geo = (self.lat is not None, self.lon is not None)
        planar = (self.x_m is not None, self.y_m is not None)
        if geo[0] != geo[1]:
            raise ValueError("give both lat and lon, or neither")
        if planar[0] != planar[1]:
            raise ValueError("give both x_m and y_m, or neither")
        if geo[0] and planar[0]:
            raise ValueError("give either lat/lon or x_m/y_m, not both")
        return self

    @property
    def kind(self) -> str | None:
        """``"geo"``, ``"planar"`` or None (no coordinates; needs distance_matrix_m)."""
        if self.lat is not None:
            return "geo"
        if self.x_m is not None:
            return "planar"
        return None


MAX_ZONES = 200
MAX_ZONE_VERTICES = 5000


class NoFlyZone(BaseModel):
    """A no-fly zone: its id and polygon, in the request's coordinates."""

    model_config = _REQ

    id: str = Field(min_length=1, max_length=200, description="Zone id, named in reasons.")
    polygon: list[Annotated[list[float], Field(min_length=2, max_length=2)]] | dict[str, Any] = (
        Field(
            description="[[lon, lat], ...] (or [[x_m, y_m], ...] for planar requests), at "
            "least 3 vertices; or a GeoJSON Polygon or MultiPolygon geometry.",
        )
    )

    def rings(self) -> list[list[list[list[float]]]]:
        """The zone as polygons of rings (exterior first), whatever form it was given in."""
        if isinstance(self.polygon, list):
            return [[self.polygon]]
        if self.polygon.get("type") == "Polygon":
            return [self.polygon["coordinates"]]
        return list(self.polygon["coordinates"])

    @model_validator(mode="after")
    def _shape(self) -> NoFlyZone:
        p = self.polygon
        if isinstance(p, dict):
            kind, coords = p.get("type"), p.get("coordinates")
            if kind not in ("Polygon", "MultiPolygon") or not isinstance(coords, list):
                raise _located_error(("polygon",), "zone_geometry",
                                     "a GeoJSON geometry here is a Polygon or MultiPolygon "
                                     "with coordinates", kind)  # fmt: skip
        polys = self.rings()
        count = 0
        for poly in polys:
            for ring in poly if isinstance(poly, list) else []:
                ok = isinstance(ring, list) and all(
                    isinstance(v, list) and len(v) in (2, 3)
                    and all(isinstance(c, int | float) and abs(c) <= 1e8 for c in v)
                    for v in ring
                )  # fmt: skip
                if not ok or len(ring) < 3:
                    raise _located_error(("polygon",), "zone_geometry",
                                         "every ring needs at least 3 [x, y] vertices of "
                                         "finite numbers", None)  # fmt: skip
                count += len(ring)
        if count > MAX_ZONE_VERTICES:
            raise _located_error(("polygon",), "zone_size",
                                 f"{count} vertices; at most {MAX_ZONE_VERTICES}", count)
        return self


class Airspace(BaseModel):
    """Where drones may not fly: zones kept out of by ``buffer_m``."""

    model_config = _REQ

    no_fly_zones: list[NoFlyZone] = Field(
        default_factory=list, max_length=MAX_ZONES, description="Zones no leg may enter."
    )
    buffer_m: float = Field(0.0, ge=0, le=1e5, description="Distance kept from every zone (m).")
