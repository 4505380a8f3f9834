"""One lane segment of an Argoverse HD map (AV1 ``LaneSegment`` / AV2 ``LaneSegment`` in one type)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from argo_common.core.typing import NDArrayFloat

TurnDirection = Literal["NONE", "LEFT", "RIGHT"]
TURN_DIRECTIONS: tuple[str, ...] = ("NONE", "LEFT", "RIGHT")


@dataclass
class LaneSegment:
    """A lane segment in the city frame.

    ``centerline`` is (M,2) or (M,3), ordered in the direction of travel; ``polygon`` is the closed
    outline (P,2) or (P,3) without the first point repeated (from the lane boundaries in AV2,
    hallucinated from the centerline with the average lane width elsewhere).
    """

    id: int
    centerline: NDArrayFloat
    polygon: NDArrayFloat
    is_intersection: bool = False
    turn_direction: TurnDirection = "NONE"
    has_traffic_control: bool = False
    predecessors: list[int] = field(default_factory=list)
    successors: list[int] = field(default_factory=list)
    l_neighbor_id: int | None = None
    r_neighbor_id: int | None = None
    lane_type: str = "VEHICLE"

    def __post_init__(self) -> None:
        if not (isinstance(self.centerline, np.ndarray) and self.centerline.dtype == np.float64):
            self.centerline = np.asarray(self.centerline, dtype=np.float64)
        if not (isinstance(self.polygon, np.ndarray) and self.polygon.dtype == np.float64):
            self.polygon = np.asarray(self.polygon, dtype=np.float64)
        if self.centerline.ndim != 2 or self.centerline.shape[1] not in (2, 3) or len(self.centerline) < 2:
            raise ValueError(f"lane {self.id}: centerline must be (M>=2, 2|3), got {self.centerline.shape}")
        if self.polygon.ndim != 2 or self.polygon.shape[1] not in (2, 3) or len(self.polygon) < 3:
            raise ValueError(f"lane {self.id}: polygon must be (P>=3, 2|3), got {self.polygon.shape}")
        if self.turn_direction not in TURN_DIRECTIONS:
            raise ValueError(
                f"lane {self.id}: turn_direction {self.turn_direction!r} not in {TURN_DIRECTIONS}"
            )

    @classmethod
    def unchecked(cls, **fields: Any) -> LaneSegment:
        """Construct without ``__post_init__`` checks: for loaders that validated every array in bulk.

        Every field must be given, with the types of the dataclass.
        """
        obj = cls.__new__(cls)
        obj.__dict__.update(fields)
        return obj

    @property
    def adjacent_ids(self) -> list[int]:
        """Left and right neighbour ids that exist."""
        return [i for i in (self.l_neighbor_id, self.r_neighbor_id) if i is not None]


@dataclass(frozen=True)
class LaneSemanticLabel:
    """The semantic attributes of a lane segment (the paper's ``get_semantic_label_of_lane``)."""

    lane_id: int
    is_intersection: bool
    turn_direction: TurnDirection
    has_traffic_control: bool
    lane_type: str
