"""The site frame: a local metric plane at a geographic origin, and the transforms between it and any CRS.

A geo-referenced site has an origin (latitude, longitude on WGS84, EPSG:4326). The simulation's world frame is the
site frame: x east, y north, metres, z up (ENU, ROS REP 103), origin at the site origin; heights are relative to
the DEM's height at the origin (:attr:`SiteFrame.height_offset_m` adds it back).

Projection: an azimuthal equidistant projection centred on the origin (PROJ ``+proj=aeqd`` on the WGS84
ellipsoid), a local tangent-plane map. Distances and azimuths from the origin are the ellipsoid's geodesic ones
exactly; between two other points the scale differs from 1 by about ρ²/(6R²) (Snyder 1987, *Map Projections — A
Working Manual*, USGS PP 1395, §25: the scale perpendicular to the radius is (ρ/R)/sin(ρ/R)), ρ the distance from
the origin, R ≈ 6371 km: 4·10⁻⁹ at 1 km, 1·10⁻⁷ at 5 km (0.1 mm per km), far below any DEM's error. UTM
instead has a scale factor of 0.9996 on its central meridian and up to ~1.001 at the zone edge (a 0.04–0.1 %
length error, 0.4–1 m per km) and a zone boundary a site may straddle; ``tests/test_site.py`` measures the plane's
error over a 5 km window against pyproj's geodesic (``pyproj.Geod.inv``).

All transforms go through pyproj with ``always_xy=True``: coordinates are (lon, lat) or (easting, northing) in that
order, as GeoJSON (RFC 7946) writes them.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from tracksim.core.config import Table, real

__all__ = ["GEOGRAPHIC_CRS", "GeoInputError", "Site", "SiteFrame", "crs_of", "is_geographic", "metres_per_degree",
           "window_scale_error"]

#: WGS84 latitude/longitude: GeoJSON's and GPX's coordinates, and the site origin's.
GEOGRAPHIC_CRS = "EPSG:4326"


def crs_of(text: Any) -> Any:
    """A ``pyproj.CRS`` from user input (``"EPSG:32632"``, a WKT or PROJ string, a rasterio CRS).

    Raises:
        ValueError: a text pyproj does not know.
    """
    from pyproj import CRS
    from pyproj.exceptions import CRSError

    try:
        return CRS.from_user_input(text if isinstance(text, str) else getattr(text, "to_wkt", lambda: text)())
    except CRSError as exc:
        raise ValueError(f"not a coordinate reference system pyproj knows ({exc})") from None


def is_geographic(crs: Any) -> bool:
    """Whether ``crs`` has angular (degree) coordinates."""
    return bool(crs_of(crs).is_geographic)


@dataclass(frozen=True)
class SiteFrame:
    """The local frame of a geo-referenced site (see the module docstring).

    Attributes:
        origin_lat_deg: Latitude of the origin on WGS84 [deg].
        origin_lon_deg: Longitude of the origin on WGS84 [deg].
        height_offset_m: Height of the local z = 0 above the DEM's vertical datum [m] (the DEM's height at the
            origin; 0 without a DEM).
        height_datum: What ``height_offset_m`` is measured from (the DEM's vertical CRS, or a description).
    """

    origin_lat_deg: float
    origin_lon_deg: float
    height_offset_m: float = 0.0
    height_datum: str = "none (no DEM)"

    @property
    def proj4(self) -> str:
        """The PROJ definition of the local plane."""
        return (f"+proj=aeqd +lat_0={self.origin_lat_deg!r} +lon_0={self.origin_lon_deg!r} +x_0=0 +y_0=0 "
                "+datum=WGS84 +units=m +no_defs +type=crs")

    @property
    def crs(self) -> Any:
        """The local plane as a ``pyproj.CRS``."""
        return crs_of(self.proj4)

    def _transformer(self, source: Any, to_local: bool) -> Any:
        wkt = crs_of(source).to_wkt()
        return _transformer(wkt, self.proj4) if to_local else _transformer(self.proj4, wkt)

    def to_local(self, x: npt.ArrayLike, y: npt.ArrayLike, crs: Any = GEOGRAPHIC_CRS
                 ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """Site-frame (x [m] east, y [m] north) of points (x, y) in ``crs`` (default lon, lat [deg])."""
        east, north = self._transformer(crs, True).transform(np.asarray(x, float), np.asarray(y, float))
        return np.asarray(east, float), np.asarray(north, float)

    def from_local(self, x_m: npt.ArrayLike, y_m: npt.ArrayLike, crs: Any = GEOGRAPHIC_CRS
                   ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """Points (x, y) in ``crs`` (default lon, lat [deg]) of site-frame coordinates (x_m, y_m) [m]."""
        a, b = self._transformer(crs, False).transform(np.asarray(x_m, float), np.asarray(y_m, float))
        return np.asarray(a, float), np.asarray(b, float)

    def lat_lon(self, x_m: npt.ArrayLike, y_m: npt.ArrayLike
                ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """(latitude, longitude) [deg] on WGS84 of site-frame points [m]."""
        lon, lat = self.from_local(x_m, y_m)
        return lat, lon

    def to_json(self) -> dict[str, Any]:
        """What ``meta.json`` records under ``"site"``: origin, the local plane's CRS, the height offset."""
        return {"origin_lat_deg": self.origin_lat_deg, "origin_lon_deg": self.origin_lon_deg,
                "crs": self.proj4, "frame": "ENU (x east, y north, z up) [m], REP 103",
                "height_offset_m": self.height_offset_m, "height_datum": self.height_datum}


@functools.lru_cache(maxsize=32)
def _transformer(source: str, target: str) -> Any:
    """The pyproj transformer between two CRS texts, (x, y) order (built once per process: building costs ms)."""
    from pyproj import Transformer

    return Transformer.from_crs(crs_of(source), crs_of(target), always_xy=True)


def metres_per_degree(lat_deg: float) -> tuple[float, float]:
    """(east, north) length of one degree of longitude and latitude at ``lat_deg`` on WGS84 [m/deg] (for sizes
    only: cell spacings and margins, never coordinates)."""
    from pyproj import Geod

    geod = Geod(ellps="WGS84")
    _, _, east = geod.inv(0.0, lat_deg, 1e-3, lat_deg)
    _, _, north = geod.inv(0.0, lat_deg - 5e-4, 0.0, lat_deg + 5e-4)
    return east * 1e3, north * 1e3


def window_scale_error(frame: SiteFrame, half_size_m: float, n: int = 41) -> float:
    """Largest relative error of a planar distance between site-frame grid points within ±``half_size_m`` against
    the geodesic on WGS84 (``pyproj.Geod.inv``) [-]: the projection's error over that window."""
    from pyproj import Geod

    geod = Geod(ellps="WGS84")
    grid = np.linspace(-half_size_m, half_size_m, n)
    x, y = (a.ravel() for a in np.meshgrid(grid, grid))
    lon, lat = frame.from_local(x, y)
    rng = np.random.default_rng(0)
    i, j = rng.integers(0, x.size, 2000), rng.integers(0, x.size, 2000)
    keep = i != j
    planar = np.hypot(x[i] - x[j], y[i] - y[j])[keep]
    _, _, geodesic = geod.inv(lon[i][keep], lat[i][keep], lon[j][keep], lat[j][keep])
    return float(np.max(np.abs(planar - geodesic) / geodesic)) if planar.size else math.nan


class GeoInputError(ValueError):
    """A site file (DEM, material map, route) that cannot be used: ``key`` is the scenario key it came from
    relative to its table (``file``, ``bounds``, …), ``value`` the offending value, ``message`` what is wrong."""

    def __init__(self, key: str, value: Any, message: str) -> None:
        self.key, self.value, self.message = key, value, message
        super().__init__(f"{key}: {value!r} — {message}")



class Site(Table):
    """The geographic origin of the site frame (x east, y north [m], ENU); unset = the route's first point if the
    route is in geographic coordinates, else the DEM's centre."""

    origin_lat_deg: real("[-90, 90] deg")
    """Latitude of the origin on WGS84 [deg]."""
    origin_lon_deg: real("[-180, 180] deg")
    """Longitude of the origin on WGS84 [deg]."""
