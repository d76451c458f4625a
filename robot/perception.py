"""What the robot sees: depth images to point clouds, clusters, colours, shapes (open3d).

The pipeline follows thesis 4.4.2 (PCL's cluster extraction and VFH recognition,
here with open3d):

1. each depth + colour frame becomes a coloured point cloud in the world frame
   (the camera's pose from odometry and the mast), the robot's own body removed;
2. frames of a scan are fused and voxel-downsampled, the floor is removed by
   RANSAC plane segmentation, and the rest is split into clusters by DBSCAN;
3. each cluster gets a position (centre of its minimum-area footprint rectangle),
   a colour (the palette hue nearest the median hue of its saturated points) and a
   global shape descriptor (:func:`shape_descriptor`);
4. a :class:`Recogniser` names the cluster ``object`` (an object on its box) or
   ``basket`` by nearest neighbour among descriptors recorded at several
   distances, as the thesis did, or ``unknown`` when nothing recorded is close.

Nothing here reads the simulator's ground truth: the inputs are :class:`Frame`
objects (pixels, the camera's intrinsics and pose, and the robot's self mask).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment

from domains.sorter import ENTITIES
from robot.libraries import import_open3d
from robot.scene import PALETTE, nominal_xy
from robot.sim import Frame

o3d = import_open3d()  # libusb from its wheel, log at errors only

VOXEL = 0.01
FLOOR_TOL = 0.012
CLUSTER_EPS = 0.035
MIN_CLUSTER = 40
DEPTH_TRUNC = 4.5


def frame_to_cloud(frame: Frame) -> o3d.geometry.PointCloud:
    """Return the frame's points (world frame, colours in [0, 1]) without the robot's body."""
    depth = frame.depth.copy()
    depth[frame.self_mask] = 0.0
    h, w = depth.shape
    fx, fy, cx, cy = frame.intrinsics
    intr = o3d.camera.PinholeCameraIntrinsic(w, h, fx, fy, cx, cy)
    rgbd = o3d.geometry.RGBDImage.create_from_color_and_depth(
        o3d.geometry.Image(np.ascontiguousarray(frame.rgb)),
        o3d.geometry.Image(np.ascontiguousarray(depth.astype(np.float32))),
        depth_scale=1.0,
        depth_trunc=DEPTH_TRUNC,
        convert_rgb_to_intensity=False,
    )
    return o3d.geometry.PointCloud.create_from_rgbd_image(rgbd, intr, frame.world_to_camera)


def fuse(frames: Sequence[Frame]) -> o3d.geometry.PointCloud:
    """Return the frames' clouds merged and downsampled to ``VOXEL`` metres."""
    cloud = o3d.geometry.PointCloud()
    for f in frames:
        cloud += frame_to_cloud(f)
    return cloud.voxel_down_sample(VOXEL)


def remove_floor(cloud: o3d.geometry.PointCloud) -> tuple[o3d.geometry.PointCloud, np.ndarray]:
    """Segment the floor plane by RANSAC; return the rest and the plane ``(a, b, c, d)``.

    The largest plane is the floor only if it is nearly horizontal; otherwise the
    plane ``z = 0`` is the start (the robot knows it stands on the floor). The
    plane is then refined by least squares on its inliers until they no longer
    change: open3d's RANSAC runs its iterations in parallel threads, so its
    winning sample varies from run to run, and the refinement makes the result
    (and with it every position the robot perceives) repeat exactly.
    """
    if len(cloud.points) < 3:
        return cloud, np.array([0.0, 0.0, 1.0, 0.0])
    plane, _ = cloud.segment_plane(FLOOR_TOL, 3, 300)
    plane = np.asarray(plane, dtype=float)
    if abs(plane[2]) < 0.95:
        plane = np.array([0.0, 0.0, 1.0, 0.0])
    if plane[2] < 0:
        plane = -plane
    pts = np.asarray(cloud.points)
    inl = np.abs(pts @ plane[:3] + plane[3]) < FLOOR_TOL
    for _ in range(10):
        if inl.sum() < 3:
            break
        plane = _fit_plane(pts[inl])
        new = np.abs(pts @ plane[:3] + plane[3]) < FLOOR_TOL
        if np.array_equal(new, inl):
            break
        inl = new
    rest = cloud.select_by_index(np.flatnonzero(~inl).tolist())
    # Points just above the floor (a shadow of the plane's noise) are floor too.
    pts = np.asarray(rest.points)
    height = pts @ plane[:3] + plane[3]
    keep = np.flatnonzero(height > FLOOR_TOL)
    return rest.select_by_index(keep.tolist()), plane


def _fit_plane(pts: np.ndarray) -> np.ndarray:
    # Least-squares plane through points: normal = the smallest singular vector.
    centre = pts.mean(axis=0)
    normal = np.linalg.svd(pts - centre, full_matrices=False)[2][-1]
    if normal[2] < 0:
        normal = -normal
    return np.array([*normal, -float(normal @ centre)])


def clusters(
    cloud: o3d.geometry.PointCloud, merge_gap: float = 0.25, max_extent: float = 0.5
) -> list[o3d.geometry.PointCloud]:
    """Split a floor-free cloud into clusters of at least ``MIN_CLUSTER`` points.

    DBSCAN finds connected pieces; two pieces whose floor footprints (x-y
    bounding boxes) come within ``merge_gap`` of each other and together fit in
    ``max_extent`` along x and y are one thing. This joins the front and back
    walls of a far basket, which DBSCAN sees apart when the basket's floor and
    side walls are hidden, while things at different places (0.8 m apart or
    more) stay separate.
    """
    if len(cloud.points) == 0:
        return []
    labels = np.asarray(cloud.cluster_dbscan(CLUSTER_EPS, 8, print_progress=False))
    pts = np.asarray(cloud.points)
    groups = [np.flatnonzero(labels == k) for k in range(int(labels.max()) + 1)]
    groups = [g for g in groups if g.size >= 8]
    boxes = [np.concatenate([pts[g, :2].min(axis=0), pts[g, :2].max(axis=0)]) for g in groups]
    parent = list(range(len(groups)))

    def root(i: int) -> int:
        while parent[i] != i:
            i = parent[i]
        return i

    for i in range(len(groups)):
        for j in range(i + 1, len(groups)):
            a, b = boxes[i], boxes[j]
            gap_x = max(a[0], b[0]) - min(a[2], b[2])
            gap_y = max(a[1], b[1]) - min(a[3], b[3])
            ra, rb = root(i), root(j)
            if ra == rb or max(gap_x, gap_y) >= merge_gap:
                continue
            lo = np.minimum(boxes[ra][:2], boxes[rb][:2])
            hi = np.maximum(boxes[ra][2:], boxes[rb][2:])
            if np.all(hi - lo <= max_extent):
                parent[rb] = ra
                boxes[ra] = np.concatenate([lo, hi])
    merged: dict[int, list[np.ndarray]] = {}
    for i, g in enumerate(groups):
        merged.setdefault(root(i), []).append(g)
    out = []
    for parts in merged.values():
        idx = np.concatenate(parts)
        if idx.size >= MIN_CLUSTER:
            out.append(cloud.select_by_index(np.sort(idx).tolist()))
    return out


def footprint_centre(xy: np.ndarray, steps: int = 90) -> tuple[np.ndarray, float]:
    """Return the centre and yaw of the minimum-area rectangle around 2-D points."""
    best = (math.inf, np.zeros(2), 0.0)
    for k in range(steps):
        a = (math.pi / 2) * k / steps
        c, s = math.cos(a), math.sin(a)
        u = xy @ np.array([c, s])
        v = xy @ np.array([-s, c])
        area = (u.max() - u.min()) * (v.max() - v.min())
        if area < best[0]:
            uc, vc = (u.max() + u.min()) / 2, (v.max() + v.min()) / 2
            best = (area, np.array([uc * c - vc * s, uc * s + vc * c]), a)
    return best[1], best[2]


_HSV_MIN_SAT = 0.35


def hue_sat_val(rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return hue (radians), saturation and value of ``(N, 3)`` colours in [0, 1]."""
    mx, mn = rgb.max(axis=1), rgb.min(axis=1)
    r, g, b = rgb[:, 0], rgb[:, 1], rgb[:, 2]
    # Hue by the hexcone's projection onto the chromaticity plane.
    hue = np.arctan2(math.sqrt(3) * (g - b), 2 * r - g - b)
    sat = np.where(mx > 0, (mx - mn) / np.maximum(mx, 1e-9), 0.0)
    return hue, sat, mx


def palette_hues() -> np.ndarray:
    """Return the hue of each palette colour."""
    return hue_sat_val(PALETTE)[0]


def colour_of(rgb: np.ndarray) -> tuple[int, float]:
    """Return the palette colour id nearest the median hue of saturated points, and its support.

    The support is the fraction of the cluster's points that were saturated enough
    to vote (the grey object on a box does not vote).
    """
    hue, sat, val = hue_sat_val(rgb)
    vote = (sat > _HSV_MIN_SAT) & (val > 0.12)
    if not vote.any():
        return -1, 0.0
    h = hue[vote]
    mean = math.atan2(float(np.sin(h).mean()), float(np.cos(h).mean()))
    d = np.abs(np.angle(np.exp(1j * (palette_hues() - mean))))
    return int(np.argmin(d)), float(vote.mean())


def shape_descriptor(cluster: o3d.geometry.PointCloud, floor_z: float = 0.0) -> np.ndarray:
    """Return the cluster's global shape descriptor (a VFH-like histogram, 49 values).

    Three normalised parts, each summing to one: the mean FPFH over the cluster's
    points (33 bins: how surface normals turn against each other, the part of VFH
    that describes the surface), a histogram of the normals' angle to the vertical
    (8 bins: the VFH viewpoint part, with gravity as the reference direction since
    the scan fuses several viewpoints), and a histogram of point heights above the
    floor over 0..0.4 m (8 bins: what distinguishes a box with an object on it from
    an open basket, which FPFH alone, being scale-free, does not).
    """
    pc = o3d.geometry.PointCloud(cluster)
    pc.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=0.03, max_nn=30))
    pts = np.asarray(pc.points)
    centre = pts.mean(axis=0)
    pc.orient_normals_towards_camera_location(centre + np.array([0.0, 0.0, 2.0]))
    fpfh = o3d.pipelines.registration.compute_fpfh_feature(
        pc, o3d.geometry.KDTreeSearchParamHybrid(radius=0.06, max_nn=60)
    )
    f = np.asarray(fpfh.data).mean(axis=1)
    f = f / max(f.sum(), 1e-12)
    normals = np.asarray(pc.normals)
    tilt = np.arccos(np.clip(np.abs(normals[:, 2]), 0.0, 1.0))
    t_hist = np.histogram(tilt, bins=8, range=(0.0, math.pi / 2))[0].astype(float)
    z_hist = np.histogram(pts[:, 2] - floor_z, bins=8, range=(0.0, 0.4))[0].astype(float)
    return np.concatenate([f, t_hist / max(t_hist.sum(), 1), z_hist / max(z_hist.sum(), 1)])


@dataclass(frozen=True)
class Percept:
    """One perceived cluster: what it is, where, its colour and how sure the robot is."""

    kind: str  # "object", "basket" or "unknown"
    position: np.ndarray  # (x, y, top z)
    color: int  # palette id, -1 when no colour was seen
    distance: float  # descriptor distance to the nearest recorded example
    n_points: int
    yaw: float = 0.0
    descriptor: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)


def describe(
    cluster: o3d.geometry.PointCloud, floor_z: float = 0.0
) -> tuple[np.ndarray, float, int, np.ndarray]:
    """Return ``(position, yaw, colour, descriptor)`` of a cluster."""
    pts = np.asarray(cluster.points)
    cols = np.asarray(cluster.colors)
    centre, yaw = footprint_centre(pts[:, :2])
    top = float(np.percentile(pts[:, 2], 99))
    color, _ = colour_of(cols)
    return np.array([centre[0], centre[1], top]), yaw, color, shape_descriptor(cluster, floor_z)


class Recogniser:
    """Nearest-neighbour recognition of clusters from descriptors recorded at several distances.

    Parameters
    ----------
    examples : list of (kind, distance, descriptor)
        The recorded views (:func:`robot.acting.record_library` makes them).
    reject : float
        An L1 descriptor distance above which a cluster is ``unknown``.
    """

    def __init__(self, examples: list[tuple[str, float, np.ndarray]], reject: float = 0.9):
        if not examples:
            raise ValueError("A Recogniser needs at least one recorded example.")
        self.kinds = [k for k, _, _ in examples]
        self.distances = np.array([d for _, d, _ in examples])
        self.matrix = np.stack([v for _, _, v in examples])
        self.reject = reject

    def classify(self, descriptor: np.ndarray) -> tuple[str, float]:
        """Return the nearest example's kind (or ``unknown``) and the L1 distance to it."""
        d = np.abs(self.matrix - descriptor).sum(axis=1)
        i = int(np.argmin(d))
        if d[i] > self.reject:
            return "unknown", float(d[i])
        return self.kinds[i], float(d[i])


def perceive(
    frames: Sequence[Frame], recogniser: Recogniser | None = None
) -> tuple[list[Percept], np.ndarray]:
    """Return the percepts of the clusters in the fused ``frames`` and all obstacle points' x, y.

    Without a recogniser every percept's kind is ``unknown``.
    """
    cloud = fuse(frames)
    rest, plane = remove_floor(cloud)
    floor_z = -plane[3] / plane[2]
    out = []
    for cl in clusters(rest):
        pos, yaw, color, desc = describe(cl, floor_z)
        kind, dist = recogniser.classify(desc) if recogniser else ("unknown", math.inf)
        out.append(Percept(kind, pos, int(color), dist, len(cl.points), float(yaw), desc))
    return out, np.asarray(rest.points)[:, :2]


@dataclass
class ArenaBelief:
    """The robot's picture of the arena: which percept stands at each of the six places."""

    positions: np.ndarray  # (6, 3): x, y, top z of O1 O2 O3 B1 B2 B3
    colors: np.ndarray  # (6,) palette ids, -1 where unseen
    found: np.ndarray  # (6,) bool
    percepts: list[Percept]
    missing: list[str]

    @property
    def complete(self) -> bool:
        """Whether every object and basket was found with a colour."""
        return bool(self.found.all() and (self.colors >= 0).all())


def assign(percepts: Sequence[Percept], max_offset: float = 0.35) -> ArenaBelief:
    """Match percepts to the Sorter's six places by kind and nearest position.

    Objects are matched to the object places, baskets to the basket places, each
    percept at most once, by the Hungarian method on floor distance; a place with
    no percept of its kind within ``max_offset`` is reported missing.
    """
    positions = np.zeros((6, 3))
    colors = np.full(6, -1, dtype=np.int64)
    found = np.zeros(6, dtype=bool)
    for kind, places in (("object", range(0, 3)), ("basket", range(3, 6))):
        cand = [p for p in percepts if p.kind == kind]
        places = list(places)
        if not cand:
            continue
        cost = np.array(
            [[np.hypot(*(p.position[:2] - np.array(nominal_xy(e)))) for p in cand] for e in places]
        )
        rows, cols = linear_sum_assignment(cost)
        for r, c in zip(rows, cols, strict=True):
            if cost[r, c] <= max_offset:
                e = places[r]
                positions[e] = cand[c].position
                colors[e] = cand[c].color
                found[e] = True
    missing = [ENTITIES[e] for e in range(6) if not found[e] or colors[e] < 0]
    for e in range(6):
        if not found[e]:
            x, y = nominal_xy(e)
            positions[e] = (x, y, 0.0)
    return ArenaBelief(positions, colors, found, list(percepts), missing)
