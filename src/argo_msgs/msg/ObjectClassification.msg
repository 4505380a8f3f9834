# One class hypothesis of an object (layout after Autoware's ObjectClassification).
uint8 UNKNOWN = 0
uint8 CAR = 1
uint8 TRUCK = 2
uint8 BUS = 3
uint8 TRAILER = 4
uint8 MOTORCYCLE = 5
uint8 BICYCLE = 6
uint8 PEDESTRIAN = 7

uint8 label
# The Argoverse class name (AV1 label_class, e.g. VEHICLE, PEDESTRIAN; AV2 categories are
# mapped to AV1 names, REGULAR_VEHICLE -> VEHICLE).
string argoverse_class
float32 probability
