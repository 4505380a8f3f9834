"""Argoverse object classes: AV1 names, the AV2 -> AV1 mapping, and coarse groups."""

from __future__ import annotations

AV1_CLASSES: tuple[str, ...] = (
    "VEHICLE",
    "PEDESTRIAN",
    "ON_ROAD_OBSTACLE",
    "LARGE_VEHICLE",
    "BICYCLE",
    "BICYCLIST",
    "BUS",
    "OTHER_MOVER",
    "TRAILER",
    "MOTORCYCLIST",
    "MOPED",
    "MOTORCYCLE",
    "STROLLER",
    "EMERGENCY_VEHICLE",
    "ANIMAL",
)

# AV2 category -> AV1 label_class (the evaluation treats VEHICLE == AV2 REGULAR_VEHICLE).
AV2_TO_AV1: dict[str, str] = {
    "REGULAR_VEHICLE": "VEHICLE",
    "LARGE_VEHICLE": "LARGE_VEHICLE",
    "BOX_TRUCK": "LARGE_VEHICLE",
    "TRUCK": "LARGE_VEHICLE",
    "TRUCK_CAB": "LARGE_VEHICLE",
    "VEHICULAR_TRAILER": "TRAILER",
    "BUS": "BUS",
    "SCHOOL_BUS": "BUS",
    "ARTICULATED_BUS": "BUS",
    "PEDESTRIAN": "PEDESTRIAN",
    "OFFICIAL_SIGNALER": "PEDESTRIAN",
    "WHEELED_RIDER": "OTHER_MOVER",
    "BICYCLE": "BICYCLE",
    "BICYCLIST": "BICYCLIST",
    "MOTORCYCLE": "MOTORCYCLE",
    "MOTORCYCLIST": "MOTORCYCLIST",
    "WHEELED_DEVICE": "OTHER_MOVER",
    "STROLLER": "STROLLER",
    "WHEELCHAIR": "OTHER_MOVER",
    "DOG": "ANIMAL",
    "ANIMAL": "ANIMAL",
    "BOLLARD": "ON_ROAD_OBSTACLE",
    "CONSTRUCTION_CONE": "ON_ROAD_OBSTACLE",
    "CONSTRUCTION_BARREL": "ON_ROAD_OBSTACLE",
    "SIGN": "ON_ROAD_OBSTACLE",
    "STOP_SIGN": "ON_ROAD_OBSTACLE",
    "MESSAGE_BOARD_TRAILER": "ON_ROAD_OBSTACLE",
    "MOBILE_PEDESTRIAN_CROSSING_SIGN": "ON_ROAD_OBSTACLE",
    "MOBILE_PEDESTRIAN_SIGN": "ON_ROAD_OBSTACLE",
    "TRAFFIC_LIGHT_TRAILER": "ON_ROAD_OBSTACLE",
    "RAILED_VEHICLE": "LARGE_VEHICLE",
}


def to_av1_class(name: str) -> str:
    """Map an AV1 or AV2 class name to its AV1 name (unknown names -> OTHER_MOVER)."""
    upper = name.strip().upper()
    if upper in AV1_CLASSES:
        return upper
    return AV2_TO_AV1.get(upper, "OTHER_MOVER")


# ObjectClassification.label constants of argo_msgs (Autoware layout).
LABEL_UNKNOWN, LABEL_CAR, LABEL_TRUCK, LABEL_BUS, LABEL_TRAILER = 0, 1, 2, 3, 4
LABEL_MOTORCYCLE, LABEL_BICYCLE, LABEL_PEDESTRIAN = 5, 6, 7

_AV1_TO_LABEL: dict[str, int] = {
    "VEHICLE": LABEL_CAR,
    "EMERGENCY_VEHICLE": LABEL_CAR,
    "LARGE_VEHICLE": LABEL_TRUCK,
    "BUS": LABEL_BUS,
    "TRAILER": LABEL_TRAILER,
    "MOTORCYCLE": LABEL_MOTORCYCLE,
    "MOTORCYCLIST": LABEL_MOTORCYCLE,
    "MOPED": LABEL_MOTORCYCLE,
    "BICYCLE": LABEL_BICYCLE,
    "BICYCLIST": LABEL_BICYCLE,
    "PEDESTRIAN": LABEL_PEDESTRIAN,
}


def autoware_label(av1_class: str) -> int:
    """argo_msgs/ObjectClassification.label for an AV1 class name."""
    return _AV1_TO_LABEL.get(to_av1_class(av1_class), LABEL_UNKNOWN)
