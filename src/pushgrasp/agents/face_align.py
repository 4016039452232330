"""Turn a proposed grasp onto the faces of the block it closes on (a heightmap-only refinement).

At a real gripper's friction a parallel-jaw grasp holds only when its closing axis lies within
the friction cone of the faces it presses (27° at μ = 0.5, `agents.antipodal`). The angle actor
regresses [sin2θ, cos2θ]; where a block can be closed across either pair of its side faces (a
cube, or any block both of whose sides fit the opening) the labels it learned from hold two
modes 90° apart, 180° apart in the code, and a regression between them points 45° off both. On
validation scenes at μ = 0.5 (seeds 900 000+, 10 episodes each) almost every failed grasp of
the grasp agent closed more than 27° off the nearest face normal: 52 of 55 on dense scenes and
24 of 25 on piles, while grasps within 19° of a face failed 1 time in 321.

So the top surface of the block at the grasp pixel is found in the heightmap (the connected
pixels within TOP_TOLERANCE of the pixel's height), and its minimum-area bounding rectangle, over
ANGLE_STEP steps, gives the block's side-face directions. θ is turned to the nearer of the two
whose width fits the opening, when the surface is a rectangle (it fills at least
MIN_RECTANGULARITY of the bounding rectangle: not a merge of touching blocks, not a curved
object) and the turn is needed (θ more than ALIGNED off a face direction).

A block nearly as wide as the opening (VPG's cubes and square slabs reach 6 cm against its
6.5 cm) leaves the fingers 2–3 mm a side, and its measured width fits the opening only
without FIT_MARGIN (`near_limit_faces`): no grasp point on the 5 mm pixel grid passes the
clearance check at a face yaw. Its face directions are used all the same, since the diagonal
the actor may propose is 8.5 cm, and the grasp is centred on the surface's centroid
(`centred_on_surface`).
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from pushgrasp.config import OCCUPIED_HEIGHT, SimConfig
from pushgrasp.geometry import direction_in_pixels, pixel_to_world, wrap_half_turn
from pushgrasp.sim.families import FIT_MARGIN

TOP_TOLERANCE = 0.006
"""Pixels within this height (m) of the grasp pixel's belong to the same block top."""
WINDOW_PX = 12
"""Half-size (pixels) of the window searched for the surface: 6 cm each way."""
MIN_PIXELS = 4
"""A surface of fewer pixels gives no direction."""
ANGLE_STEP = np.radians(1.0)
"""Resolution of the bounding-rectangle search."""
MIN_RECTANGULARITY = 0.7
"""A surface filling less of its bounding rectangle is not one block's top."""
ALIGNED = np.radians(10.0)
"""θ within this of a face direction is left as the actor proposed it."""

PARTIAL_RECTANGULARITY = 0.5
"""A surface filling less than MIN_RECTANGULARITY but at least this share of its bounding
rectangle (a top partly covered by another block, or cut by a neighbour of its height) still
gives the directions θ is turned to (`partial_directions`), but no face-aligned grasp."""

WHOLE_WINDOW_PX = 24
"""Half-size (pixels, 12 cm) of the window in which a block's whole top surface is found: the
longest blocks of the families (12 cm) fit it from either end, and the diagonal of the largest
block that fits the opening from any of its pixels."""
CENTRED_ACROSS_PX = 2.0
"""A grasp centred on a near-limit block (centred_on_surface) stays within this many pixels of
the centroid across the closing axis (1 cm: the fingers are 2 cm wide)."""

RAMP_PX = 2
"""A side of a top surface ramps (`ramps`) when this many pixels (1 cm) beyond its edge the
object still continues, lower than the top but above the fingertips."""
RAMP_TIP_MARGIN = 0.003
"""A ramp pixel lies at least this far (m) above the fingertips (clearance.TIP_CLEARANCE)."""

_ANGLES = np.arange(0.0, np.pi / 2, ANGLE_STEP)


def top_surface(heightmap: np.ndarray, pixel, window_px: int = WINDOW_PX,
                tolerance: float = TOP_TOLERANCE) -> np.ndarray:
    """(N, 2) (row, col) of the connected pixels within tolerance of the pixel's height."""
    hm = np.asarray(heightmap)
    r, c = int(pixel[0]), int(pixel[1])
    r0, c0 = max(r - window_px, 0), max(c - window_px, 0)
    win = hm[r0:r + window_px + 1, c0:c + window_px + 1]
    h = float(hm[r, c])
    same = (np.abs(win - h) <= tolerance) & (win > OCCUPIED_HEIGHT)
    labels, _ = ndimage.label(same)
    mine = labels[r - r0, c - c0]
    if mine == 0:
        return np.zeros((0, 2), dtype=np.int64)
    rows, cols = np.nonzero(labels == mine)
    return np.stack([rows + r0, cols + c0], axis=1)


def face_directions(heightmap: np.ndarray, pixel, cfg: SimConfig):
    """((yaw_a, width_a), (yaw_b, width_b)) of the top surface's bounding rectangle at pixel,
    yaw_b = yaw_a + 90°, widths in metres along each; None where the surface is too small or
    not rectangular."""
    return surface_directions(top_surface(heightmap, pixel), cfg)


def surface_directions(pts: np.ndarray, cfg: SimConfig, min_fill: float = MIN_RECTANGULARITY):
    """face_directions of the surface pts ((N, 2) row, col, as top_surface gives); None where
    it fills less than min_fill of its bounding rectangle."""
    if len(pts) < MIN_PIXELS:
        return None
    xy = pixel_to_world(pts, cfg)
    xy = xy - xy.mean(axis=0)
    u = np.stack([np.cos(_ANGLES), np.sin(_ANGLES)], axis=1)  # (A, 2)
    along, across = xy @ u.T, xy @ np.stack([-u[:, 1], u[:, 0]], axis=1).T
    ext_a = np.ptp(along, axis=0) + cfg.pixel_size
    ext_b = np.ptp(across, axis=0) + cfg.pixel_size
    k = int(np.argmin(ext_a * ext_b))
    if len(pts) * cfg.pixel_size ** 2 < min_fill * ext_a[k] * ext_b[k]:
        return None
    a = float(_ANGLES[k])
    return (a, float(ext_a[k])), (a + np.pi / 2, float(ext_b[k]))


def ramps(heightmap: np.ndarray, pts: np.ndarray, yaw: float, cfg: SimConfig) -> bool:
    """Whether the surface pts ((N, 2) row, col, as top_surface gives) slopes away along yaw on
    either side: beyond most of its edge pixels along yaw, the next RAMP_PX pixels descend
    step by step and stay between the surface's lowest pixel and the fingertips (grasp_depth
    below its mean height). A wall drops at once, to the table or a lower neighbour; a taller
    neighbour is the clearance check's. A triangular prism on its base shows the camera a
    ridge whose bounding rectangle looks like a box's top, and closing across the ridge presses
    its sloping faces: on 100 validation shape clusters (seeds 900 000+) 59 of the full
    system's 75 failed grasps were on prisms lying on their base (scripts/failures_by_kind.py)."""
    hm = np.asarray(heightmap)
    if len(pts) < MIN_PIXELS:
        return False
    heights = hm[pts[:, 0], pts[:, 1]]
    top, low = float(np.mean(heights)), float(np.min(heights))
    tip = top - cfg.gripper.grasp_depth + RAMP_TIP_MARGIN
    u = direction_in_pixels(yaw)
    along = (pts - pts.mean(axis=0)) @ u
    u = u / np.max(np.abs(u))  # one whole pixel a step along the nearer grid axis or diagonal
    n = hm.shape[0]
    for sign in (1.0, -1.0):
        edge = pts[sign * along >= np.max(sign * along) - 0.5]
        steps = np.rint(edge[:, None, :] + sign * np.arange(1, RAMP_PX + 1)[None, :, None]
                        * u).astype(np.int64)  # (E, RAMP_PX, 2)
        inside = np.all((steps >= 0) & (steps < n), axis=(1, 2))
        if not inside.any():
            continue
        h = hm[steps[inside, :, 0], steps[inside, :, 1]]  # (E', RAMP_PX)
        below = np.concatenate([np.full((len(h), 1), top), h], axis=1)
        ramp = np.all((h > tip) & (h < low) & (np.diff(below, axis=1) < 0), axis=1)
        if ramp.mean() > 0.5:
            return True
    return False


def without_ramps(heightmap: np.ndarray, pts: np.ndarray, dirs, cfg: SimConfig):
    """face_directions dirs of the surface pts with each direction that `ramps` given an
    infinite width: no grasp closes on sloping faces as if on a box's walls (None stays None)."""
    if dirs is None:
        return None
    return tuple((y, np.inf if ramps(heightmap, pts, y, cfg) else w) for y, w in dirs)


def partial_directions(heightmap: np.ndarray, pixel, cfg: SimConfig):
    """face_directions of a top that is not a whole rectangle but fills at least
    PARTIAL_RECTANGULARITY of its bounding rectangle: a block partly covered keeps the
    rectangle's directions (within a few degrees where a quarter of it is hidden), and its
    widths are those of the part in view, which the block's may exceed. On validation piles at
    μ = 0.5 (seeds 900 020+), 22 of the grasp agent's 39 failures closed 35–45° off the faces of
    a level block whose top face_directions could not read."""
    return surface_directions(top_surface(heightmap, pixel), cfg, PARTIAL_RECTANGULARITY)


def _fitting(dirs, cfg: SimConfig) -> list[float]:
    """The yaws of dirs (face_directions) whose width fits the opening with FIT_MARGIN a side."""
    limit = cfg.gripper.max_opening - 2 * FIT_MARGIN
    return [y for y, w in dirs if w <= limit]


def aligned_yaws(dirs, theta: float, cfg: SimConfig, near: bool = False) -> list[float]:
    """Yaws a grasp may close at, best first, given the face directions dirs of its block
    (face_directions, or None): theta itself where it lies within ALIGNED of a direction that
    fits the opening (or where no direction is known, or none fits: the estimate cannot judge
    it), then the fitting directions nearest theta first. With near (dirs are those of
    near_limit_faces), the directions that fit without the margin count as fitting."""
    fitting = _fitting(dirs, cfg) if dirs is not None else []
    if near and dirs is not None:
        fitting = [y for y, w in dirs if w <= cfg.gripper.max_opening]
    if not fitting:
        return [theta]
    off = [abs(float(wrap_half_turn(y - theta))) for y in fitting]
    order = [float(wrap_half_turn(fitting[i])) for i in np.argsort(off)]
    return [theta, *order] if min(off) <= ALIGNED else order


def is_face_aligned(dirs, theta: float, cfg: SimConfig, near: bool = False) -> bool:
    """Whether the face directions dirs (face_directions, or None) hold one that fits the
    opening with FIT_MARGIN a side within ALIGNED of theta: an antipodal grasp by the heightmap
    alone. With near (dirs of a near_limit top), the top must be square, neither width more
    than a pixel over the opening: a square top is one cube or square slab, while the long
    near-limit tops of validation packed clusters were two blocks of one height side by side
    (3 grasps trusted there, 3 failed)."""
    if dirs is None:
        return False
    if near:
        square = max(w for _, w in dirs) <= cfg.gripper.max_opening + cfg.pixel_size
        fitting = [y for y, _ in dirs] if square else []
    else:
        fitting = _fitting(dirs, cfg)
    return any(abs(float(wrap_half_turn(y - theta))) <= ALIGNED for y in fitting)


def near_limit(dirs, cfg: SimConfig) -> bool:
    """Whether the face directions dirs (face_directions, or None) hold none whose width fits
    the opening with FIT_MARGIN a side, but one that fits the opening itself: too little room
    for a grasp point on the pixel grid to be checked clear, or centred by whole pixels."""
    return (dirs is not None and not _fitting(dirs, cfg)
            and any(w <= cfg.gripper.max_opening for _, w in dirs))


def near_limit_faces(heightmap: np.ndarray, pixel, cfg: SimConfig, top: np.ndarray | None = None):
    """surface_directions of the whole top surface at pixel (top, or top_surface within
    WHOLE_WINDOW_PX) where they are near_limit and it touches neither that window's edge nor
    the heightmap's; else None. A surface cut by the window or the map's edge (touching blocks
    of one height, a block partly out of view) shows widths that are not its block's."""
    if top is None:
        top = top_surface(heightmap, pixel, WHOLE_WINDOW_PX)
    r, c, n = int(pixel[0]), int(pixel[1]), np.asarray(heightmap).shape[0]
    lo = (max(r - WHOLE_WINDOW_PX, 0), max(c - WHOLE_WINDOW_PX, 0))  # the map's edge, if nearer
    hi = (min(r + WHOLE_WINDOW_PX, n - 1), min(c + WHOLE_WINDOW_PX, n - 1))
    if len(top) < MIN_PIXELS or np.any(top == lo) or np.any(top == hi):
        return None
    dirs = surface_directions(top, cfg)
    return dirs if near_limit(dirs, cfg) else None


def centred_on_surface(top: np.ndarray, pixel, yaw: float) -> np.ndarray:
    """The pixel of the top surface top ((N, 2), as top_surface gives) nearest its centroid
    along the closing axis at yaw, within CENTRED_ACROSS_PX of it across (pixel where there is
    none): a centre good to a fraction of a pixel along the axis, where a pixel's 5 mm is more
    than the fingers have."""
    if not len(top):
        return np.asarray(pixel, dtype=np.int64)
    rel = top - top.mean(axis=0)
    along = np.abs(rel @ direction_in_pixels(yaw))
    across = np.abs(rel @ direction_in_pixels(yaw + np.pi / 2))
    cost = np.where(across <= CENTRED_ACROSS_PX, along + 0.1 * across, np.inf)
    if not np.isfinite(cost).any():
        return np.asarray(pixel, dtype=np.int64)
    return top[int(np.argmin(cost))].astype(np.int64)
