"""Typed configuration of the tracker core (the node's ROS parameters mirror these keys)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields
from typing import Any

from argo_tracker.core.errors import TrackerConfigError


@dataclass
class RoiConfig:
    #: "driveable_area": keep points on the driveable area (the paper); "roi": the driveable area
    #: dilated by 5 m (argoverse-api); "segment": cluster the points of the 5 m ROI, then keep the
    #: segments with at least ``min_driveable_fraction`` of their points on the driveable area (a
    #: car parked across the kerb keeps all its points; walls and bushes off the road go).
    layer: str = "driveable_area"
    min_driveable_fraction: float = 0.25
    #: Grow the driveable area by this much before cropping (0: the paper's exact crop). Cars
    #: parked across the kerb keep their points; the map tile is dilated once, when fetched.
    driveable_margin_m: float = 0.5
    #: Points farther than this from the ego vehicle (xy) are dropped before anything else.
    max_range_m: float = 100.0
    #: Points above the ground by more than this are dropped (trees, signs, overhangs).
    max_height_above_ground_m: float = 2.7


@dataclass
class GroundConfig:
    #: "map": HD-map ground height with the reference rule |z-h| <= thr or z < h; "plane": RANSAC plane.
    method: str = "map"
    threshold_m: float = 0.3
    ransac_iterations: int = 40
    ransac_max_points: int = 4000
    #: Plane fitting only considers points whose z (egovehicle frame) is below this.
    ransac_max_z_m: float = 0.5
    #: The plane method fits one plane per cell of this size (xy, egovehicle frame) to follow slopes.
    ransac_cell_m: float = 40.0


@dataclass
class SegmentationConfig:
    #: "dbscan": DBSCAN on a scipy KD-tree; "sklearn": scikit-learn DBSCAN; "grid": BEV connected components.
    method: str = "dbscan"
    voxel_size_m: float = 0.25
    eps_m: float = 0.6
    min_samples: int = 2
    min_points: int = 8


@dataclass
class DetectionConfig:
    #: Gates on the segment's BEV extent (the longer / shorter side of its min-area rectangle).
    min_length_m: float = 1.0
    max_length_m: float = 7.5
    max_width_m: float = 3.5
    min_height_m: float = 1.0
    max_height_m: float = 3.2
    #: A segment's own points must span at least this much in z (a single scan line does not).
    min_vertical_extent_m: float = 0.25
    #: The segment height is this percentile of its points' z above the ground.
    height_percentile: float = 95.0
    #: Volume of the BEV rectangle x height: low, because a car seen end-on is a thin sliver.
    min_volume_m3: float = 0.1
    max_volume_m3: float = 60.0
    #: Segments closer than this (bounding-box centres) merge when the union still fits a vehicle.
    merge_distance_m: float = 3.0
    #: ... and the union's length must not exceed this (two cars bumper to bumper stay apart).
    merge_max_length_m: float = 6.3
    #: Segments up to this far apart (centres) merge when the union fits in the predefined box
    #: (``box_size_m`` length x width: pieces of one car, e.g. a distant car's rear face and roof
    #: edge; 0: off).
    merge_box_fit_distance_m: float = 3.5
    #: Segments whose centres lie in one track's predicted box (grown by this on every side)
    #: merge when the union fits a vehicle (< 0: off).
    track_merge_margin_m: float = 0.3
    #: ... grown by this along the track's heading instead (a distant car's front and rear).
    track_merge_along_margin_m: float = 1.75
    #: Points between the segmentation cap (roi.max_height_above_ground_m) and this height mark
    #: tall structures; a segment with more than ``max_tall_fraction`` of its points under such
    #: cells is dropped (1.0 disables the test).
    tall_cap_m: float = 3.0
    max_tall_fraction: float = 0.3
    #: Complete a partially seen segment towards the predefined box on the side hidden from the
    #: sensor (off: the paper's plain smallest-enclosing-circle centre).
    complete_hidden_side: bool = True
    #: A segment this thin (its min-area rectangle's width) shows a single face of a car.
    single_face_max_width_m: float = 0.35
    #: The one predefined vehicle box of the paper (length, width, height).
    box_size_m: tuple[float, float, float] = (4.5, 1.9, 1.6)
    #: A segment longer than ``max_length_m`` (up to ``oversize_max_length_m``) whose height
    #: reaches this is a truck or bus seen whole (cars stay under ~2 m; AV2's regular vehicles
    #: at most 2.5 m box height). A track left unmatched in that sweep whose prediction lies in
    #: its footprint (grown by ``oversize_margin_m``) was following pieces of it: it is marked as
    #: a large vehicle for good, kept so that it absorbs the truck's fragments, never reported as
    #: a vehicle (<= 0: off). A car beside the truck is matched to its own detection.
    oversize_min_height_m: float = 2.0
    oversize_max_length_m: float = 20.0
    oversize_margin_m: float = 0.5


@dataclass
class AssociationConfig:
    gate_m: float = 3.5
    #: Second pass for tracks with at least ``recovery_min_hits`` hits left unmatched: this wider
    #: gate against the detections left unmatched (0 or <= gate_m: off). Two hits: a track's first
    #: velocity (a single face seen next as an L: a centroid jump) can be metres off.
    recovery_gate_m: float = 6.0
    recovery_min_hits: int = 2
    #: ... where a track with at least ``moving_lateral_min_hits`` hits, outside an
    #: intersection, never takes a detection more than this far beside its heading (0: no such
    #: test): the car in the next lane, or the one stopped beside a stopped car, is not a car that
    #: ran ahead of its prediction. (In an intersection a turning car's track lags its turn
    #: sideways, most of all when the car turned while hidden.)
    recovery_lateral_gate_m: float = 3.0
    #: A lost moving track (``reid_moving_min_speed_mps``) is never re-identified, even within
    #: ``gate_m``, with a detection farther than this beside its heading: a hidden car turns up
    #: ahead of or behind its prediction, not a lane width (3.5 m) sideways in the next lane
    #: (0: no such test). Not applied in the second pass, where a track lagging a turn is
    #: routinely 3-6 m off sideways.
    moving_lateral_gate_m: float = 3.0
    #: ... once the track has this many hits (a young track's velocity can be metres off).
    moving_lateral_min_hits: int = 10
    max_coast_frames: int = 5
    #: A track is reported once it has this many hits (1: report at birth).
    min_hits: int = 2
    #: Added to the assignment cost of the tracks not yet reported (fewer than ``min_hits``
    #: hits): a fragment born beside a car lagging its turn no longer takes the car's detection
    #: from the car's track (0: plain Hungarian).
    tentative_penalty_m: float = 1.0
    #: Report tracks while they coast on their motion model.
    report_coasting: bool = True
    #: An unmatched detection inside an existing track's box footprint is a fragment of that car:
    #: it starts no new track.
    suppress_births_in_tracks: bool = True
    #: ... the footprint grown by this much along the track's heading (a car split into its front
    #: and rear ends while it pulls away, or passing a roadside obstacle: its front merged with the
    #: obstacle lies ~4 m ahead of the rear its track keeps). Half a car: the next car in the
    #: queue (>= 6 m centre to centre) is still born.
    suppress_margin_m: float = 2.25
    #: Two tracks matched this sweep with one's centre inside the other's box footprint (scaled
    #: by ``duplicate_overlap``) follow fragments of one car: the weaker (fewer hits, then the
    #: younger id) is dropped.
    drop_duplicate_tracks: bool = True
    duplicate_overlap: float = 1.0
    #: Tracks with at least ``reid_min_hits`` hits that ran out of coasting frames stay hidden
    #: (predicted, not reported) for this many more sweeps; a new detection inside such a track's
    #: gate gets the old id back (0: off).
    reid_max_frames: int = 90
    reid_min_hits: int = 2
    #: Late re-identification: a track with 2 .. min(min_hits, this) hits (not reported yet)
    #: inside a lost track's re-id gate hands over to the lost track (< 2: off).
    reid_young_max_hits: int = 2
    #: Re-identification gate: squared Mahalanobis distance on the predicted position covariance
    #: (at least ``gate_m`` in metres, never farther than ``reid_max_gate_m``).
    reid_chi2: float = 9.21
    reid_max_gate_m: float = 15.0
    #: Lost tracks moving at least this fast are re-identified along their path: within
    #: ``reid_along_fraction`` of the distance travelled while hidden (or the gates above) ahead
    #: of or behind the prediction, and never more than ``reid_lateral_gate_m`` beside it.
    reid_moving_min_speed_mps: float = 1.0
    reid_along_fraction: float = 0.25
    reid_lateral_gate_m: float = 1.75
    #: ... and along every lane-graph branch (straight on, the turns) ahead of where they were last
    #: seen, placed at the distance travelled since (up to ``reid_path_max_length_m``): a car that
    #: turned in an intersection while hidden.
    reid_lane_paths: bool = True
    reid_path_max_length_m: float = 120.0
    #: Re-id gates are tried in order of trust: a birth within ``gate_m`` of a lost track's
    #: prediction, then the wider gates above, then the reach envelope below; a lost track only
    #: takes a birth through a wider gate when no lost track reaches it through a tighter one
    #: (a hidden car's tight gate is not outbid by an old track whose covariance has grown).
    #: Reach envelope (< 0: off): a moving lost track can be anywhere along its path (lane-graph
    #: branches, else straight on) from the near end of the along-path gate to where it gets
    #: accelerating at this rate from its peak speed: [(1 - reid_along_fraction) v_now t,
    #: v_peak t + a t^2 / 2 + gate_m], with v_peak the fastest of its last
    #: ``reid_peak_speed_frames`` filtered speeds (a car whose speed estimate collapsed as it went
    #: out of sight or lagged in a turn, or that sped up while hidden).
    reid_envelope_accel_mps2: float = 3.0
    reid_peak_speed_frames: int = 10
    #: ... and a lost track that was stopped on a lane (slower than ``reid_moving_min_speed_mps``)
    #: along the lane-graph branches through its place, either way along its heading, from a
    #: standing start: [0, a t^2 / 2 + gate_m] (a car that drove off from a light while hidden).
    reid_envelope_from_stop: bool = True
    #: A track born within ``recovery_gate_m`` of an established observed track (its sibling: a
    #: second fragment of that car) that the sibling loses to in the next sweeps (the sibling
    #: unmatched, the young track matched within ``recovery_gate_m`` of it, at most this many
    #: hits) hands its measurement to the sibling and goes (< 2: off).
    sibling_handover_max_hits: int = 3


@dataclass
class MotionConfig:
    #: "cv": constant velocity; "static": zero-velocity random walk.
    model: str = "cv"
    process_accel_std_mps2: float = 2.0
    measurement_pos_std_m: float = 0.4
    measurement_vel_std_mps: float = 1.5
    icp_enabled: bool = True
    icp_iterations: int = 4
    icp_max_points: int = 32
    icp_max_correspondence_m: float = 1.0
    #: ICP velocities only from segments at least this wide (an L-shape, not a single face).
    icp_min_width_m: float = 0.0
    max_speed_mps: float = 35.0
    #: While unobserved (coasting or lost), a track on a lane (confidence at least
    #: ``coast_lane_min_confidence``, not in an intersection) moving along it (within
    #: ``coast_lane_max_angle_deg``) keeps only the along-lane part of its velocity.
    coast_follow_lane: bool = True
    coast_lane_min_confidence: float = 0.3
    coast_lane_max_angle_deg: float = 30.0
    #: Coordinated-turn prediction: a track's yaw rate is the turn of its ICP velocity
    #: measurements over the last ``turn_rate_window_s`` (0: off, plain constant velocity), from
    #: at least ``turn_rate_min_measurements`` of them, each at least ``turn_rate_min_speed_mps``
    #: fast; clipped to ``max_turn_rate_radps`` and multiplied by ``turn_rate_coast_decay`` for
    #: each sweep without a velocity measurement.
    turn_rate_window_s: float = 0.8
    turn_rate_min_measurements: int = 4
    turn_rate_min_speed_mps: float = 2.0
    max_turn_rate_radps: float = 0.7
    turn_rate_coast_decay: float = 0.8


@dataclass
class OrientationConfig:
    lane_snap: bool = True
    #: Snap to the lane direction when the segment has at most this many points (the paper's "few").
    lane_snap_max_points: int = 600
    lane_snap_min_confidence: float = 0.3
    #: Above this speed the heading comes from the velocity.
    motion_min_speed_mps: float = 1.5


@dataclass
class CameraMaskConfig:
    enabled: bool = False
    #: A cluster is kept when at least this fraction of its projected points lands on a mask pixel.
    min_inside_fraction: float = 0.3


@dataclass
class TrackerConfig:
    roi: RoiConfig = field(default_factory=RoiConfig)
    ground: GroundConfig = field(default_factory=GroundConfig)
    segmentation: SegmentationConfig = field(default_factory=SegmentationConfig)
    detection: DetectionConfig = field(default_factory=DetectionConfig)
    association: AssociationConfig = field(default_factory=AssociationConfig)
    motion: MotionConfig = field(default_factory=MotionConfig)
    orientation: OrientationConfig = field(default_factory=OrientationConfig)
    camera_mask: CameraMaskConfig = field(default_factory=CameraMaskConfig)
    #: Class name given to every track (the tracker detects vehicles).
    label_class: str = "VEHICLE"

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        checks = [
            (self.roi.layer in ("driveable_area", "roi", "segment"), f"roi.layer {self.roi.layer!r}"),
            (self.ground.method in ("map", "plane"), f"ground.method {self.ground.method!r}"),
            (
                self.segmentation.method in ("dbscan", "sklearn", "grid"),
                f"segmentation.method {self.segmentation.method!r}",
            ),
            (self.motion.model in ("cv", "static"), f"motion.model {self.motion.model!r}"),
            (self.roi.max_range_m > 0, "roi.max_range_m must be > 0"),
            (self.ground.threshold_m >= 0, "ground.threshold_m must be >= 0"),
            (self.segmentation.voxel_size_m > 0, "segmentation.voxel_size_m must be > 0"),
            (self.segmentation.eps_m > 0, "segmentation.eps_m must be > 0"),
            (self.association.gate_m > 0, "association.gate_m must be > 0"),
            (self.association.max_coast_frames >= 0, "association.max_coast_frames must be >= 0"),
            (self.association.min_hits >= 1, "association.min_hits must be >= 1"),
            (self.association.reid_max_frames >= 0, "association.reid_max_frames must be >= 0"),
            (len(self.detection.box_size_m) == 3, "detection.box_size_m needs 3 values"),
        ]
        bad = [msg for ok, msg in checks if not ok]
        if bad:
            raise TrackerConfigError("invalid tracker config: " + "; ".join(bad))

    # --- flat dotted keys (ROS parameters, CLI overrides) -------------------------------------
    def to_flat(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for f in fields(self):
            value = getattr(self, f.name)
            if hasattr(value, "__dataclass_fields__"):
                for k, v in asdict(value).items():
                    out[f"{f.name}.{k}"] = list(v) if isinstance(v, tuple) else v
            else:
                out[f.name] = value
        return out

    @classmethod
    def from_flat(cls, values: dict[str, Any]) -> TrackerConfig:
        cfg = cls()
        cfg.update_flat(values)
        return cfg

    def update_flat(self, values: dict[str, Any]) -> None:
        for key, value in values.items():
            section, _, name = key.partition(".")
            if not name:
                if not hasattr(self, section) or section == "validate":
                    raise TrackerConfigError(f"unknown tracker parameter {key!r}")
                setattr(self, section, value)
                continue
            sub = getattr(self, section, None)
            if (
                sub is None
                or not hasattr(sub, "__dataclass_fields__")
                or name not in sub.__dataclass_fields__
            ):
                raise TrackerConfigError(f"unknown tracker parameter {key!r}")
            current = getattr(sub, name)
            if isinstance(current, tuple):
                value = tuple(float(v) for v in value)
            elif isinstance(current, bool):
                value = bool(value)
            elif isinstance(current, int):
                value = int(value)
            elif isinstance(current, float):
                value = float(value)
            setattr(sub, name, value)
        self.validate()


#: One line per parameter (the node declares each with this description).
DESCRIPTIONS: dict[str, str] = {
    "roi.layer": "driveable_area (paper) | roi (5 m dilated) | segment (cluster ROI, keep segments on the road)",
    "roi.min_driveable_fraction": "layer=segment: fraction of a segment's points that must lie on the driveable area",
    "roi.driveable_margin_m": "grow the driveable area by this much before cropping (0 = the paper's crop)",
    "roi.max_range_m": "drop points farther than this from the ego vehicle (xy, m)",
    "roi.max_height_above_ground_m": "drop points higher than this above the ground (m)",
    "ground.method": "map (HD-map ground height) | plane (RANSAC plane fitting)",
    "ground.threshold_m": "ground when |z - h| <= this (or below the ground), m",
    "ground.ransac_iterations": "RANSAC hypotheses per plane (scored at once)",
    "ground.ransac_max_points": "RANSAC scores hypotheses on at most this many points",
    "ground.ransac_max_z_m": "plane fitting uses points below this z (egovehicle frame, m)",
    "ground.ransac_cell_m": "one plane per cell of this size (m), a global plane as fallback",
    "segmentation.method": "dbscan (KD-tree DBSCAN) | sklearn (scikit-learn DBSCAN) | grid (BEV components)",
    "segmentation.voxel_size_m": "BEV voxel size of the downsampling before clustering (m)",
    "segmentation.eps_m": "DBSCAN neighbourhood radius (m)",
    "segmentation.min_samples": "DBSCAN core-point weight (points in the neighbourhood)",
    "segmentation.min_points": "segments with fewer points are dropped",
    "detection.min_length_m": "vehicle gate: min length of the segment's min-area rectangle (m)",
    "detection.max_length_m": "vehicle gate: max length (m)",
    "detection.max_width_m": "vehicle gate: max width (m)",
    "detection.min_height_m": "vehicle gate: min height above ground (m)",
    "detection.max_height_m": "vehicle gate: max height above ground (m)",
    "detection.oversize_min_height_m": "a segment too long for a vehicle and this tall is a truck/bus: unmatched tracks in it are not reported (m; <= 0 off)",
    "detection.oversize_max_length_m": "truck/bus segments: at most this long (m)",
    "detection.oversize_margin_m": "truck/bus segments: footprint grown by this (m)",
    "detection.min_vertical_extent_m": "vehicle gate: min z span of the segment's own points (m)",
    "detection.height_percentile": "segment height = this percentile of its z above the ground",
    "detection.min_volume_m3": "vehicle gate: min rectangle x height volume (m^3)",
    "detection.max_volume_m3": "vehicle gate: max volume (m^3)",
    "detection.merge_distance_m": "merge segments closer than this when the union fits a vehicle (m)",
    "detection.merge_max_length_m": "max length of a merged segment (m)",
    "detection.merge_box_fit_distance_m": "merge segments this far apart when the union fits in the predefined box (m; 0 = off)",
    "detection.track_merge_margin_m": "merge segments inside one predicted track box grown by this (m; < 0 = off)",
    "detection.track_merge_along_margin_m": "track-box fragment merging: the box grown by this along the heading (m)",
    "detection.tall_cap_m": "points between the height cap and this mark tall structures (m)",
    "detection.max_tall_fraction": "drop segments with more of their points under tall structures (1 = off)",
    "detection.complete_hidden_side": "complete single-face segments towards the box on the hidden side",
    "detection.single_face_max_width_m": "a segment this thin shows a single face (m)",
    "detection.box_size_m": "the predefined vehicle box [length, width, height] (m)",
    "association.gate_m": "Hungarian association gate on centroid distance (m)",
    "association.recovery_gate_m": "second-pass gate for established unmatched tracks (m; <= gate_m: off)",
    "association.recovery_min_hits": "tracks with at least this many hits get the second pass",
    "association.recovery_lateral_gate_m": "second pass: a track with moving_lateral_min_hits hits, outside intersections, takes no detection farther than this beside its heading (m; 0: off)",
    "association.tentative_penalty_m": "assignment cost added to tracks not yet reported (m; 0: plain Hungarian)",
    "association.moving_lateral_gate_m": "re-id: a lost moving track's detection at most this far beside its heading, even within gate_m (m; 0: off)",
    "association.moving_lateral_min_hits": "the moving lateral gate applies to tracks with at least this many hits",
    "association.max_coast_frames": "unmatched tracks coast this many sweeps before removal",
    "association.min_hits": "report a track once it has this many detections",
    "association.report_coasting": "report tracks while they coast",
    "association.suppress_births_in_tracks": "no new track from a detection inside an existing track's box",
    "association.suppress_margin_m": "birth suppression: the track box grown by this along its heading (m)",
    "association.drop_duplicate_tracks": "of two matched tracks with one inside the other's box, drop the weaker",
    "association.duplicate_overlap": "duplicate test: the box footprint scaled by this",
    "association.reid_max_frames": "lost tracks stay hidden this many sweeps to get their id back (0 = off)",
    "association.reid_min_hits": "only tracks with at least this many hits are kept for re-identification",
    "association.reid_young_max_hits": "late re-id: unreported tracks up to this many hits hand over to a lost track (< 2: off)",
    "association.reid_chi2": "re-identification gate: squared Mahalanobis distance on the predicted position",
    "association.reid_max_gate_m": "re-identification never farther than this (m)",
    "association.reid_moving_min_speed_mps": "lost tracks at least this fast are re-identified along their path (m/s)",
    "association.reid_along_fraction": "re-id along the path: this fraction of the distance travelled while hidden",
    "association.reid_lateral_gate_m": "re-id of a moving track: at most this far beside its predicted path (m)",
    "association.reid_lane_paths": "re-id moving tracks also along the lane-graph branches (turns) ahead of them",
    "association.reid_path_max_length_m": "lane-graph re-id: branches followed at most this far (m)",
    "association.reid_envelope_accel_mps2": "re-id reach envelope: acceleration bound along the path (m/s^2; < 0 = off)",
    "association.reid_envelope_from_stop": "re-id reach envelope also for lost tracks stopped on a lane (driving off while hidden)",
    "association.reid_peak_speed_frames": "re-id reach envelope: peak speed over this many recent observations",
    "association.sibling_handover_max_hits": "a young track born beside an established one hands over to it when it loses its car (< 2: off)",
    "motion.model": "cv (constant velocity) | static",
    "motion.process_accel_std_mps2": "Kalman process noise: acceleration std (m/s^2)",
    "motion.measurement_pos_std_m": "Kalman measurement noise: position std (m)",
    "motion.measurement_vel_std_mps": "Kalman measurement noise: ICP velocity std (m/s)",
    "motion.icp_enabled": "measure velocity by ICP between consecutive segments",
    "motion.icp_iterations": "ICP iterations",
    "motion.icp_max_points": "ICP subsamples each segment to this many points",
    "motion.icp_max_correspondence_m": "ICP correspondence radius (m)",
    "motion.max_speed_mps": "reject ICP velocities above this (m/s)",
    "motion.coast_follow_lane": "unobserved tracks on a lane keep only the along-lane part of their velocity",
    "motion.coast_lane_min_confidence": "coasting along the lane needs at least this lane-direction confidence",
    "motion.coast_lane_max_angle_deg": "coast along the lane only when the velocity is within this angle of it (deg)",
    "motion.turn_rate_window_s": "turn-aware prediction: yaw rate from the ICP velocities' turn over this long (s; 0: off)",
    "motion.turn_rate_min_measurements": "turn-aware prediction: at least this many ICP velocities in the window",
    "motion.turn_rate_min_speed_mps": "turn-aware prediction: only for tracks at least this fast (m/s)",
    "motion.max_turn_rate_radps": "turn-aware prediction: yaw rate clipped to this (rad/s)",
    "motion.turn_rate_coast_decay": "turn-aware prediction: yaw rate multiplied by this per sweep without an ICP velocity",
    "motion.icp_min_width_m": "use ICP velocities only from segments at least this wide (m)",
    "orientation.lane_snap": "snap headings to the lane direction (paper)",
    "orientation.lane_snap_max_points": "snap only segments with at most this many points",
    "orientation.lane_snap_min_confidence": "snap only when the lane-direction confidence is at least this",
    "orientation.motion_min_speed_mps": "heading from the velocity above this speed (m/s)",
    "camera_mask.enabled": "prune clusters outside every camera instance mask",
    "camera_mask.min_inside_fraction": "keep clusters with at least this fraction of projections on a mask",
    "label_class": "class name given to every track",
}
