"""The built-in procedural town: lane graph, driveable area, sloped ground, signal, traffic.

Layout (city "SYN", metres): a main street along x (two lanes each way) that bends north through a
60 m-radius curve at its east end, crossed at the origin by a side street along y (one lane each
way) at a signalised intersection with turn connectors and four pedestrian crossings. The ground
rises gently (about 1 % with a slow swell). Traffic follows the lanes with the intelligent driver
model: vehicles pick routes at random through the intersection (straight, left, right), stop at
red lights, change lanes on the main street, leave at the map edges and are replaced at the
entries; pedestrians walk the sidewalks and cross at the crossings. The ego is the first vehicle
(main street eastbound, straight through the intersection).

The map is written as an AV2 log map directory (``log_map_archive_<log>____SYN_city_0.json``,
``<log>_ground_height_surface____SYN.npy`` float16 at 0.3 m, ``<log>___img_Sim2_city.json``), the
layout ``argo_map_server.core.ArgoverseMap.load`` reads; rendering uses the same geometry in memory.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import uuid
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np
import shapely

from argo_common.core.typing import NDArrayFloat
from argo_synth.core.mapview import PolygonMapView
from argo_synth.core.raycast import Cuboids
from argo_synth.core.scenarios.av1_csv import smoothed_yaw, typical_size
from argo_synth.core.scene import SWEEP_PERIOD_NS, Frame, Scenario, yaw_pose
from argo_synth.core.sensor import EGO_ORIGIN_HEIGHT_M

CITY_NAME = "SYN"
LANE_WIDTH_M = 3.6
ZONE_HALF_M = 12.0  # the intersection box |x|, |y| <= 12 m
SEGMENT_MAX_M = 40.0
GROUND_RES_M = 0.3
GROUND_BASE_M = 5.0
SIGNAL_GREEN_S, SIGNAL_ALL_RED_S = 11.0, 3.0
START_TIMESTAMP_NS = 315_970_000_000_000_000  # a 2020 GPS-epoch time like the real logs


def ground_height(xy: NDArrayFloat) -> NDArrayFloat:
    """Gently sloped town ground: ~1.2 % along x, 0.8 % along y, a 0.4 m swell."""
    p = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    return (
        GROUND_BASE_M
        + 0.012 * p[:, 0]
        + 0.008 * p[:, 1]
        + 0.4 * np.sin(p[:, 0] / 70.0) * np.cos(p[:, 1] / 90.0)
    )


def _polyline_length(p: NDArrayFloat) -> NDArrayFloat:
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])


def _resample(p: NDArrayFloat, step_m: float = 1.0) -> NDArrayFloat:
    s = _polyline_length(p)
    n = max(int(np.ceil(s[-1] / step_m)), 1) + 1
    q = np.linspace(0.0, s[-1], n)
    return np.stack([np.interp(q, s, p[:, 0]), np.interp(q, s, p[:, 1])], axis=1)


def _normals(p: NDArrayFloat) -> NDArrayFloat:
    t = np.gradient(p, axis=0)
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    return np.stack([-t[:, 1], t[:, 0]], axis=1)  # left of the direction of travel


def _bezier(p0: NDArrayFloat, h0: NDArrayFloat, p3: NDArrayFloat, h3: NDArrayFloat) -> NDArrayFloat:
    d = 0.45 * float(np.linalg.norm(p3 - p0))
    c1, c2 = p0 + d * h0, p3 - d * h3
    u = np.linspace(0.0, 1.0, max(int(np.ceil(2.0 * d)) + 2, 6))[:, None]
    return (1 - u) ** 3 * p0 + 3 * (1 - u) ** 2 * u * c1 + 3 * (1 - u) * u**2 * c2 + u**3 * p3


@dataclass
class Lane:
    id: int
    centerline: NDArrayFloat  # (M, 2) in the direction of travel
    successors: list[int] = field(default_factory=list)
    predecessors: list[int] = field(default_factory=list)
    left_neighbor_id: int | None = None
    right_neighbor_id: int | None = None
    is_intersection: bool = False
    approach: str | None = (
        None  # "A" / "B" on the last segment before the intersection (stop line at its end)
    )
    turn: str = "NONE"

    @cached_property
    def length_m(self) -> float:  # read only once the town is built
        return float(_polyline_length(self.centerline)[-1])

    def boundaries(self) -> tuple[NDArrayFloat, NDArrayFloat]:
        n = _normals(self.centerline)
        return self.centerline + 0.5 * LANE_WIDTH_M * n, self.centerline - 0.5 * LANE_WIDTH_M * n


@dataclass
class Town:
    lanes: dict[int, Lane]
    driveable: shapely.Geometry
    crossings: list[tuple[NDArrayFloat, NDArrayFloat]]
    sidewalks: list[NDArrayFloat]
    signal_offset_s: float
    city_name: str = CITY_NAME

    def signal_green(self, approach: str, t_s: float) -> bool:
        cycle = 2.0 * (SIGNAL_GREEN_S + SIGNAL_ALL_RED_S)
        ph = (t_s + self.signal_offset_s) % cycle
        if approach == "A":
            return ph < SIGNAL_GREEN_S
        return SIGNAL_GREEN_S + SIGNAL_ALL_RED_S <= ph < 2 * SIGNAL_GREEN_S + SIGNAL_ALL_RED_S

    def map_view(self) -> PolygonMapView:
        return PolygonMapView(
            self.city_name, self.driveable, ground_height, [ln.centerline for ln in self.lanes.values()]
        )


def _road_reference() -> dict[str, NDArrayFloat]:
    arc = np.radians(np.linspace(-90.0, 0.0, 95))
    main = np.concatenate(
        [
            np.stack([np.linspace(-220.0, 200.0, 421), np.zeros(421)], axis=1),
            np.stack([200.0 + 60.0 * np.cos(arc[1:]), 60.0 + 60.0 * np.sin(arc[1:])], axis=1),
            np.stack([np.full(140, 260.0), np.linspace(61.0, 200.0, 140)], axis=1),
        ]
    )
    side = np.stack([np.zeros(401), np.linspace(-200.0, 200.0, 401)], axis=1)
    return {"A": main, "B": side}


def build_town(seed: int = 0) -> Town:
    """The town's lane graph and areas (geometry is fixed; the seed shifts the signal phase)."""
    refs = _road_reference()
    lanes_per_dir = {"A": 2, "B": 1}
    lanes: dict[int, Lane] = {}
    next_id = [1_000_000]

    def new_lane(cl: NDArrayFloat, **kw: object) -> Lane:
        lane = Lane(next_id[0], cl, **kw)  # type: ignore[arg-type]
        lanes[lane.id] = lane
        next_id[0] += 1
        return lane

    in_zone = lambda p: (np.abs(p[:, 0]) <= ZONE_HALF_M) & (np.abs(p[:, 1]) <= ZONE_HALF_M)  # noqa: E731
    entries: list[tuple[Lane, str, int]] = []  # lanes ending at the zone: (lane, road, lane index)
    exits: list[tuple[Lane, str, int]] = []  # lanes starting at the zone
    for road, ref in refs.items():
        ref = _resample(ref)
        outside = ~in_zone(ref)
        # Pieces of the reference line outside the intersection box.
        breaks = np.flatnonzero(np.diff(outside.astype(int)) != 0) + 1
        pieces = [
            seg for seg in np.split(np.arange(ref.shape[0]), breaks) if outside[seg[0]] and seg.size > 2
        ]
        for idx in pieces:
            piece = ref[idx]
            n = _normals(piece)
            for direction in (+1, -1):
                chains: list[list[Lane]] = []
                for i in range(lanes_per_dir[road]):
                    offset = -(0.5 + i) * LANE_WIDTH_M  # right-hand traffic: lanes right of the reference
                    cl = piece + direction * offset * n
                    cl = cl if direction > 0 else cl[::-1]
                    s = _polyline_length(cl)
                    n_seg = max(int(np.ceil(s[-1] / SEGMENT_MAX_M)), 1)
                    cuts = np.searchsorted(s, np.linspace(0.0, s[-1], n_seg + 1)[1:-1])
                    chain = [new_lane(c) for c in np.split(cl, cuts) if c.shape[0] >= 2]
                    # np.split leaves a gap between consecutive pieces: share the cut point.
                    for a, b in itertools.pairwise(chain):
                        a.centerline = np.vstack([a.centerline, b.centerline[:1]])
                        a.successors.append(b.id)
                        b.predecessors.append(a.id)
                    chains.append(chain)
                    touches_zone_end = np.max(np.abs(cl[-1])) <= ZONE_HALF_M + 1.5
                    touches_zone_start = np.max(np.abs(cl[0])) <= ZONE_HALF_M + 1.5
                    if touches_zone_end:
                        chain[-1].approach = road
                        entries.append((chain[-1], road, i))
                    if touches_zone_start:
                        exits.append((chain[0], road, i))
                # Same-direction neighbours, segment by segment (chains are split alike).
                for i in range(len(chains) - 1):
                    for inner, outer in zip(chains[i], chains[i + 1]):
                        outer.left_neighbor_id = inner.id
                        inner.right_neighbor_id = outer.id
    for lane_in, road_in, i_in in entries:
        p0 = lane_in.centerline[-1]
        h0 = p0 - lane_in.centerline[-2]
        h0 /= np.linalg.norm(h0)
        for lane_out, road_out, i_out in exits:
            p3 = lane_out.centerline[0]
            h3 = lane_out.centerline[1] - p3
            h3 /= np.linalg.norm(h3)
            turn_deg = np.degrees(np.arctan2(h0[0] * h3[1] - h0[1] * h3[0], float(h0 @ h3)))
            if abs(turn_deg) > 150.0:
                continue
            if abs(turn_deg) < 30.0:
                if road_in != road_out or i_in != i_out:
                    continue
                turn = "NONE"
            elif turn_deg > 0:
                if i_in != 0 or i_out != 0:
                    continue  # left turns from and into the inner lane
                turn = "LEFT"
            else:
                if i_in != lanes_per_dir[road_in] - 1 or i_out != lanes_per_dir[road_out] - 1:
                    continue  # right turns from and into the outer lane
                turn = "RIGHT"
            conn = new_lane(_bezier(p0, h0, p3, h3), is_intersection=True, turn=turn)
            conn.predecessors.append(lane_in.id)
            conn.successors.append(lane_out.id)
            lane_in.successors.append(conn.id)
            lane_out.predecessors.append(conn.id)
    polys = []
    for lane in lanes.values():
        left, right = lane.boundaries()
        polys.append(shapely.Polygon(np.vstack([left, right[::-1]])).buffer(0.05))
    polys.append(shapely.box(-ZONE_HALF_M, -ZONE_HALF_M, ZONE_HALF_M, ZONE_HALF_M))
    area = shapely.union_all(polys).buffer(0.5).buffer(-0.5)
    # Crossings just outside the box on every arm; sidewalks 2.5 m off the kerb near the junction.
    crossings = []
    for ax in (np.array([1.0, 0.0]), np.array([0.0, 1.0])):
        half = (2 * LANE_WIDTH_M if ax[1] == 0 else LANE_WIDTH_M) + 0.5
        perp = np.array([-ax[1], ax[0]])
        for sgn in (-1.0, 1.0):
            c = perp * sgn * (ZONE_HALF_M - 2.0)
            e1 = np.stack([c - half * ax - 1.5 * perp, c + half * ax - 1.5 * perp])
            e2 = np.stack([c - half * ax + 1.5 * perp, c + half * ax + 1.5 * perp])
            crossings.append((e1, e2))
    walk = 2 * LANE_WIDTH_M + 2.5
    sidewalks = [
        np.array([[-90.0, walk], [-ZONE_HALF_M + 2.0, walk], [-ZONE_HALF_M + 2.0, -walk], [-90.0, -walk]]),
        np.array([[90.0, -walk], [ZONE_HALF_M - 2.0, -walk], [ZONE_HALF_M - 2.0, walk], [90.0, walk]]),
        np.array(
            [
                [-LANE_WIDTH_M - 2.5, 80.0],
                [-LANE_WIDTH_M - 2.5, ZONE_HALF_M - 2.0],
                [LANE_WIDTH_M + 2.5, ZONE_HALF_M - 2.0],
                [LANE_WIDTH_M + 2.5, 80.0],
            ]
        ),
    ]
    rng = np.random.default_rng([int(seed), 11])
    return Town(lanes, area, crossings, sidewalks, float(rng.uniform(0.0, 28.0)))


# ----------------------------------------------------------------------------------------- map files
def procedural_log_id(seed: int) -> str:
    return str(uuid.UUID(hashlib.md5(f"argo-synth procedural town seed {seed}".encode()).hexdigest()))


def write_av2_map(town: Town, map_dir: str | Path, log_id: str) -> Path:
    """Write the town as an AV2 log map directory; returns the JSON path."""
    d = Path(map_dir)
    d.mkdir(parents=True, exist_ok=True)

    def pts(p: NDArrayFloat) -> list[dict[str, float]]:
        z = ground_height(p)
        return [
            {"x": round(float(a), 3), "y": round(float(b), 3), "z": round(float(c), 3)}
            for (a, b), c in zip(p, z)
        ]

    lane_json = {}
    for lane in town.lanes.values():
        left, right = lane.boundaries()
        lane_json[str(lane.id)] = {
            "id": lane.id,
            "is_intersection": lane.is_intersection,
            "lane_type": "VEHICLE",
            "left_lane_boundary": pts(left),
            "left_lane_mark_type": "NONE"
            if lane.is_intersection
            else ("DASHED_WHITE" if lane.left_neighbor_id else "SOLID_YELLOW"),
            "right_lane_boundary": pts(right),
            "right_lane_mark_type": "NONE"
            if lane.is_intersection
            else ("DASHED_WHITE" if lane.right_neighbor_id else "SOLID_WHITE"),
            "successors": lane.successors,
            "predecessors": lane.predecessors,
            "right_neighbor_id": lane.right_neighbor_id,
            "left_neighbor_id": lane.left_neighbor_id,
        }
    geoms = list(getattr(town.driveable, "geoms", [town.driveable]))
    areas = {
        str(2_000_000 + i): {"area_boundary": pts(np.asarray(g.exterior.coords)[:-1]), "id": 2_000_000 + i}
        for i, g in enumerate(geoms)
    }
    crossings = {
        str(3_000_000 + i): {"edge1": pts(e1), "edge2": pts(e2), "id": 3_000_000 + i}
        for i, (e1, e2) in enumerate(town.crossings)
    }
    json_path = d / f"log_map_archive_{log_id}____{town.city_name}_city_0.json"
    json_path.write_text(
        json.dumps({"pedestrian_crossings": crossings, "lane_segments": lane_json, "drivable_areas": areas})
    )
    # Ground height over the driveable area's bounds + 40 m, NaN beyond 40 m of it (like AV2).
    lo = np.floor(np.asarray(town.driveable.bounds[:2]) - 40.0)
    hi = np.ceil(np.asarray(town.driveable.bounds[2:]) + 40.0)
    n_x = int(np.ceil((hi[0] - lo[0]) / GROUND_RES_M))
    n_y = int(np.ceil((hi[1] - lo[1]) / GROUND_RES_M))
    gx, gy = np.meshgrid(lo[0] + GROUND_RES_M * np.arange(n_x), lo[1] + GROUND_RES_M * np.arange(n_y))
    xy = np.stack([gx.ravel(), gy.ravel()], axis=1)
    h = ground_height(xy)
    # The 40 m band, tested on 3 m blocks (10 × 10 cells) and spread back to the cells.
    near = town.driveable.buffer(40.0)
    shapely.prepare(near)
    block = 10
    bx = lo[0] + GROUND_RES_M * (np.arange(0, n_x, block) + 0.5 * block)
    by = lo[1] + GROUND_RES_M * (np.arange(0, n_y, block) + 0.5 * block)
    bgx, bgy = np.meshgrid(bx, by)
    inside = shapely.contains_xy(near, bgx, bgy)
    mask = np.repeat(np.repeat(inside, block, axis=0), block, axis=1)[:n_y, :n_x]
    h[~mask.ravel()] = np.nan
    np.save(
        d / f"{log_id}_ground_height_surface____{town.city_name}.npy", h.reshape(n_y, n_x).astype(np.float16)
    )
    # img = s · (R · city + t): pixel (col, row) = (city - lo) / res.
    (d / f"{log_id}___img_Sim2_city.json").write_text(
        json.dumps({"R": [1.0, 0.0, 0.0, 1.0], "t": [float(-lo[0]), float(-lo[1])], "s": 1.0 / GROUND_RES_M})
    )
    return json_path


# ----------------------------------------------------------------------------------------- traffic
@dataclass
class _Agent:
    track_id: str
    label_class: str
    size_m: NDArrayFloat
    route: list[int]
    s_m: float
    speed_mps: float
    desired_mps: float
    lc_offset: NDArrayFloat = field(default_factory=lambda: np.zeros(2))
    lc_start_s: float = -1.0
    alive: bool = True
    history: dict[int, NDArrayFloat] = field(default_factory=dict)  # sweep -> xy


class _Traffic:
    """IDM car following on lane routes, red-light stops, lane changes, entries and exits."""

    A_MAX, B_COMF, T_GAP, S0 = 1.5, 2.5, 1.3, 2.5
    LC_DURATION_S = 4.0

    def __init__(self, town: Town, rng: np.random.Generator) -> None:
        self.town = town
        self.rng = rng
        self.lanes = town.lanes
        self.agents: list[_Agent] = []
        self.entries = [lid for lid, ln in self.lanes.items() if not ln.predecessors]
        self._paths: dict[tuple[int, ...], tuple[NDArrayFloat, NDArrayFloat]] = {}
        self._length = {lid: ln.length_m for lid, ln in self.lanes.items()}

    def path(self, route: list[int]) -> tuple[NDArrayFloat, NDArrayFloat]:
        """The route's polyline (K, 2) and its arc length (K,), cached per route."""
        key = tuple(route)
        hit = self._paths.get(key)
        if hit is None:
            cls = [self.lanes[i].centerline for i in route]
            p = np.vstack([cls[0]] + [c[1:] for c in cls[1:]])
            hit = (p, _polyline_length(p))
            if len(self._paths) > 5000:
                self._paths.clear()
            self._paths[key] = hit
        return hit

    def extend(self, a: _Agent, ahead_m: float = 120.0) -> None:
        total = sum(self._length[i] for i in a.route)
        while total - a.s_m < ahead_m:
            succ = self.lanes[a.route[-1]].successors
            if not succ:  # the route leaves the map: nothing to add, passed lanes still go
                break
            nxt = int(succ[self.rng.integers(len(succ))])
            a.route.append(nxt)
            total += self._length[nxt]
        # Drop lanes already passed (keep the current one): ``s_m`` is along ``route[0]``.
        while len(a.route) > 1 and a.s_m > self._length[a.route[0]]:
            a.s_m -= self._length[a.route[0]]
            a.route.pop(0)

    def spawn(self, route: list[int], s_m: float, speed: float, ego: bool = False) -> _Agent:
        cls = "VEHICLE" if ego or self.rng.random() > 0.12 else "LARGE_VEHICLE"
        tid = str(uuid.UUID(bytes=self.rng.bytes(16), version=4))
        a = _Agent(
            tid,
            cls,
            typical_size(cls, self.rng),
            list(route),
            s_m,
            speed,
            float(self.rng.uniform(8.0, 12.5)) if not ego else 10.0,
        )
        self.agents.append(a)
        self.extend(a)
        return a

    def position(self, a: _Agent, t_s: float) -> NDArrayFloat:
        p, s = self.path(a.route)
        xy = np.array([np.interp(a.s_m, s, p[:, 0]), np.interp(a.s_m, s, p[:, 1])])
        if a.lc_start_s >= 0.0:
            u = np.clip((t_s - a.lc_start_s) / self.LC_DURATION_S, 0.0, 1.0)
            xy = xy + a.lc_offset * (1.0 - (3 * u**2 - 2 * u**3))
        return xy

    def step(self, t_s: float, dt: float, ego: _Agent | None, walkers_xy: NDArrayFloat | None = None) -> None:
        """Advance every vehicle by ``dt``; vehicles yield to ``walkers_xy`` (W,2) on their path."""
        live = [a for a in self.agents if a.alive]
        pos = np.array([self.position(a, t_s) for a in live]).reshape(-1, 2)
        for k, a in enumerate(live):
            p, s = self.path(a.route)
            # Leader: another agent within 1.6 m of my path ahead (up to 80 m).
            ahead = (s > a.s_m) & (s < a.s_m + 80.0)
            gap, v_lead = np.inf, 0.0
            if ahead.any() and len(live) > 1:
                pa, sa = p[ahead], s[ahead]
                d = np.linalg.norm(pos[:, None, :] - pa[None, :, :], axis=-1)  # (N, K)
                d[k] = np.inf
                j = np.argmin(d, axis=1)
                close = d[np.arange(len(live)), j] < 1.6
                if close.any():
                    cand = np.flatnonzero(close)
                    g = (
                        sa[j[cand]]
                        - a.s_m
                        - 0.5 * (a.size_m[0] + np.array([live[c].size_m[0] for c in cand]))
                    )
                    m = int(np.argmin(g))
                    gap, v_lead = float(g[m]), live[cand[m]].speed_mps
            if ahead.any() and walkers_xy is not None and walkers_xy.size:
                pa, sa = p[ahead], s[ahead]
                d = np.linalg.norm(walkers_xy[:, None, :] - pa[None, :, :], axis=-1)
                j = np.argmin(d, axis=1)
                on_path = d[np.arange(walkers_xy.shape[0]), j] < 2.2
                g = sa[j[on_path]] - a.s_m - 0.5 * a.size_m[0] - 1.5
                g = g[g > -0.5]  # a walker already beside the bonnet no longer blocks
                if g.size and float(g.min()) < gap:
                    gap, v_lead = max(float(g.min()), 0.1), 0.0
            # Red light: a virtual stopped leader at the stop line of the approach lane ahead.
            acc_s = 0.0
            for lid in a.route:
                ln = self.lanes[lid]
                acc_s += ln.length_m
                if acc_s - a.s_m > 80.0:
                    break
                if ln.approach and not self.town.signal_green(ln.approach, t_s):
                    d_stop = acc_s - a.s_m - 0.5 * a.size_m[0] + self.S0 - 1.0  # nose 1 m before the line
                    if d_stop > 0.5 * a.speed_mps**2 / 6.0 and d_stop < gap:  # can still stop comfortably
                        gap, v_lead = max(d_stop, 0.1), 0.0
                    break
            v = a.speed_mps
            s_star = self.S0 + v * self.T_GAP + v * (v - v_lead) / (2.0 * np.sqrt(self.A_MAX * self.B_COMF))
            acc = self.A_MAX * (1.0 - (v / a.desired_mps) ** 4 - (max(s_star, 0.0) / max(gap, 0.1)) ** 2)
            acc = float(np.clip(acc, -8.0, self.A_MAX))
            a.speed_mps = max(v + acc * dt, 0.0)
            a.s_m += a.speed_mps * dt
            self.extend(a)  # s_m back onto the lane the car is on now
            # Lane change onto a same-direction neighbour that is free (not the ego, not in the junction).
            ln = self.lanes[a.route[0]]
            if a is not ego and a.lc_start_s < 0 and a.speed_mps > 4.0 and self.rng.random() < 0.004:
                nb = ln.left_neighbor_id if ln.left_neighbor_id is not None else ln.right_neighbor_id
                if nb is not None and a.s_m <= ln.length_m:
                    frac = a.s_m / ln.length_m
                    new_s = frac * self.lanes[nb].length_m
                    # the car starts the change where it is now: the offset decays from there
                    old_xy = self.position(a, t_s)
                    trial = _Agent(
                        a.track_id, a.label_class, a.size_m, [nb], new_s, a.speed_mps, a.desired_mps
                    )
                    new_xy = self.position(trial, t_s)
                    others = np.delete(pos, k, axis=0)
                    if others.size == 0 or np.min(np.linalg.norm(others - new_xy, axis=1)) > 12.0:
                        a.route, a.s_m = [nb], new_s
                        a.lc_offset, a.lc_start_s = old_xy - new_xy, t_s
                        self.extend(a)  # the new lane's route ahead
            if a.s_m >= sum(self._length[i] for i in a.route) - 0.5:
                a.alive = False  # left the map
        # Entries: a new vehicle when the entry lane's first 25 m are clear.
        live_pos = np.array([self.position(a, t_s) for a in self.agents if a.alive]).reshape(-1, 2)
        for lid in self.entries:
            if self.rng.random() < 0.03:
                p0 = self.lanes[lid].centerline[0]
                if live_pos.size == 0 or np.min(np.linalg.norm(live_pos - p0, axis=1)) > 25.0:
                    self.spawn([lid], 0.0, 8.0)


@dataclass
class _Walker:
    track_id: str
    size_m: NDArrayFloat
    path: NDArrayFloat
    s_m: float
    speed_mps: float
    wait_s: float


def main_street_entry(town: Town) -> Lane:
    """The lane where the main street enters the town eastbound, outer lane (the ego's start)."""
    return min(
        (
            ln
            for ln in town.lanes.values()
            if not ln.predecessors
            and ln.centerline[0, 0] < -200
            and ln.centerline[1, 0] > ln.centerline[0, 0]
        ),
        key=lambda ln: ln.centerline[0, 1],
    )


def procedural_scenario(
    seed: int = 0,
    num_sweeps: int = 150,
    num_vehicles: int = 18,
    num_pedestrians: int = 5,
    map_dir: str | Path | None = None,
) -> Scenario:
    """Build the town, simulate ``num_sweeps`` sweeps of traffic at 10 Hz, optionally write the map."""
    town = build_town(seed)
    rng = np.random.default_rng([int(seed), 12])
    traffic = _Traffic(town, rng)
    # The ego: main street eastbound, outer lane, 100 m before the junction, then straight through.
    start = main_street_entry(town)
    route = [start.id]
    while len(route) < 40:  # straight through the intersection
        succ = town.lanes[route[-1]].successors
        if not succ:
            break
        straight = [i for i in succ if town.lanes[i].turn == "NONE"]
        route.append(straight[0] if straight else succ[0])
    ego = traffic.spawn(route, 105.0, 9.0, ego=True)
    pool = [ln for ln in town.lanes.values() if not ln.is_intersection]
    while len(traffic.agents) < num_vehicles + 1:
        ln = pool[int(rng.integers(len(pool)))]
        s0 = float(rng.uniform(0.0, ln.length_m))
        xy0 = np.array(
            [np.interp(s0, _polyline_length(ln.centerline), ln.centerline[:, i]) for i in range(2)]
        )
        taken = [traffic.position(a, 0.0) for a in traffic.agents]
        if all(np.linalg.norm(xy0 - q) > 15.0 for q in taken):
            traffic.spawn([ln.id], s0, float(rng.uniform(3.0, 10.0)))
    walkers = [
        _Walker(
            str(uuid.UUID(bytes=rng.bytes(16), version=4)),
            typical_size("PEDESTRIAN", rng),
            _resample(town.sidewalks[i % len(town.sidewalks)], 0.5),
            float(rng.uniform(0, 60)),
            float(rng.uniform(1.1, 1.6)),
            0.0,
        )
        for i in range(num_pedestrians)
    ]
    dt, sub = 0.1, 2
    ped_hist: dict[str, dict[int, NDArrayFloat]] = {w.track_id: {} for w in walkers}
    for k in range(num_sweeps):
        t_s = k * dt
        for a in traffic.agents:
            if a.alive:
                a.history[k] = traffic.position(a, t_s)
        walkers_xy = np.zeros((0, 2))
        for w in walkers:
            s = _polyline_length(w.path)
            ss = w.s_m % (2 * s[-1])
            ss = ss if ss <= s[-1] else 2 * s[-1] - ss  # there and back again
            ped_hist[w.track_id][k] = np.array(
                [np.interp(ss, s, w.path[:, 0]), np.interp(ss, s, w.path[:, 1])]
            )
            walkers_xy = np.vstack([walkers_xy, ped_hist[w.track_id][k]])
            w.s_m += w.speed_mps * dt
        for j in range(sub):
            traffic.step(t_s + j * dt / sub, dt / sub, ego, walkers_xy)
    # Yaw from the smoothed motion of every track; the ego's pose comes from its own track.
    times = dt * np.arange(num_sweeps)

    def track_states(
        hist: dict[int, NDArrayFloat], moving_mps: float
    ) -> tuple[np.ndarray, NDArrayFloat, NDArrayFloat]:
        ks = np.array(sorted(hist))
        xy = np.array([hist[i] for i in ks])
        yaw, _, _ = smoothed_yaw(times[ks], xy, moving_mps)
        return ks, xy, yaw

    view = town.map_view()
    tracks = []
    for a in traffic.agents:
        if not a.history:
            continue
        ks, xy, yaw = track_states(a.history, 0.5)
        if len(ks) and not np.any(np.linalg.norm(np.diff(xy, axis=0), axis=1) > 0.02):
            d, _ = view.lane_direction(xy[:1])
            yaw[:] = np.arctan2(d[0, 1], d[0, 0])
        tracks.append((a.track_id, a.label_class, a.size_m, dict(zip(ks.tolist(), zip(xy, yaw))), a is ego))
    for w in walkers:
        ks, xy, yaw = track_states(ped_hist[w.track_id], 0.2)
        tracks.append((w.track_id, "PEDESTRIAN", w.size_m, dict(zip(ks.tolist(), zip(xy, yaw))), False))
    ego_track = next(t for t in tracks if t[4])
    frames = []
    for k in range(num_sweeps):
        exy, eyaw = ego_track[3][k]
        pose = yaw_pose(np.r_[exy, ground_height(exy[None])[0] + EGO_ORIGIN_HEIGHT_M], float(eyaw))
        here = [t for t in tracks if not t[4] and k in t[3]]
        if here:
            xy = np.array([t[3][k][0] for t in here])
            size = np.array([t[2] for t in here])
            z = ground_height(xy) + 0.5 * size[:, 2]
            boxes = Cuboids.from_yaw(np.c_[xy, z], np.array([t[3][k][1] for t in here]), size)
        else:
            boxes = Cuboids.empty()
        frames.append(
            Frame(
                START_TIMESTAMP_NS + k * SWEEP_PERIOD_NS,
                pose,
                tuple(t[0] for t in here),
                tuple(t[1] for t in here),
                boxes,
            )
        )
    log_id = procedural_log_id(seed)
    if map_dir is not None:
        write_av2_map(town, map_dir, log_id)
    return Scenario(
        name=f"procedural-{log_id}",
        kind="procedural",
        city_name=town.city_name,
        source=f"procedural town (argo-synth, seed {seed})",
        scene_map=view,
        frames=frames,
        ground_fallback_z_m=GROUND_BASE_M,
        notes={
            "log_id": log_id,
            "lanes": len(town.lanes),
            "vehicles": sum(1 for t in tracks if t[1] != "PEDESTRIAN"),
            "pedestrians": len(walkers),
            "signal_offset_s": town.signal_offset_s,
        },
    )
