"""Specific errors of argo_map_server (rosbags style): each names the file or item and what was wrong."""

from __future__ import annotations

from pathlib import Path


class MapError(Exception):
    """Base class of every error raised by argo_map_server."""


class MapFormatError(MapError):
    """A map file or directory is missing, unreadable, or not in the expected Argoverse format."""

    def __init__(self, path: Path | str, what: str) -> None:
        self.path = Path(path)
        self.what = what
        super().__init__(f"{self.path}: {what}")


class UnknownCityError(MapError, KeyError):
    """A query named a city that is not loaded (or named none while several are)."""

    def __init__(self, city_name: str | None, loaded: list[str]) -> None:
        self.city_name = city_name
        self.loaded = loaded
        if city_name is None:
            msg = f"city_name is required: several cities are loaded {loaded}"
        else:
            msg = f"city {city_name!r} is not loaded (loaded: {loaded})"
        super().__init__(msg)

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0])


class UnknownLaneError(MapError, KeyError):
    """A lane segment id that the map of the city does not hold."""

    def __init__(self, lane_id: int, city_name: str) -> None:
        self.lane_id = lane_id
        self.city_name = city_name
        super().__init__(f"lane segment {lane_id} is not in the {city_name} map")

    def __str__(self) -> str:
        return str(self.args[0])


class MissingLayerError(MapError):
    """A raster layer (ground height, driveable area, ROI) the map of a city does not have."""

    def __init__(self, layer: str, city_name: str) -> None:
        self.layer = layer
        self.city_name = city_name
        super().__init__(f"the {city_name} map has no {layer} layer")


class InvalidQueryError(MapError, ValueError):
    """A query argument with the wrong shape or values (e.g. points that are not (N,2) or (N,3))."""
