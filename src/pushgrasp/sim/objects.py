"""Object descriptions: rigid objects made of convex parts (scene format 2).

An object is one rigid body: parts laid out in its frame, a colour and a density. A part is a
MuJoCo primitive (box, cylinder, capsule, ellipsoid, sphere; MJCF's `size` meaning) or a mesh,
and a mesh part *is its convex hull*: the hull's vertices and outward triangles are what MuJoCo
gets, so its convex collision and its ray casts meet the same surface, and so does every camera
here (sim.raycast). The boxes of format-1 files are single-part objects (`ObjectSpec.from_box`).

`parse_object` reads one object dict of a scene file and refuses, in one line naming the file,
the object and the field, what cannot be simulated: an unknown type, a size of the wrong length,
a missing or unreadable mesh, non-finite vertices, a hull without volume or with more than
MAX_HULL_VERTICES vertices, and an object wider than the open gripper at every yaw.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pushgrasp.config import MAX_HULL_VERTICES, PART_TYPES, SimConfig

SIZE_LENGTHS = {"box": 3, "cylinder": 2, "capsule": 2, "ellipsoid": 3, "sphere": 1}
"""How many numbers MJCF's `size` has for each primitive (a mesh has none)."""
MIN_HULL_VOLUME = 1e-9
"""m³ (1 mm³): a hull smaller than this is flat or degenerate, a part without volume."""
DEFAULT_RGB = (0.8, 0.55, 0.3)
"""Colour of an object whose description gives none (a wooden toy block's)."""
WIDTH_YAWS = np.radians(np.arange(180))
"""Yaws (1° steps over half a turn; a width repeats after 180°) at which widths are taken."""
OBJECT_KEYS = ("pose", "rgb", "density", "parts", "name")
PART_KEYS = ("type", "size", "pos", "quat", "file", "vertices", "scale")


def quat_to_rot(q) -> np.ndarray:
    """3 × 3 rotation of a quaternion (w, x, y, z), MuJoCo's order (normalised first)."""
    w, x, y, z = np.asarray(q, dtype=np.float64) / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def convex_hull(points, where: str = "mesh") -> tuple[np.ndarray, np.ndarray]:
    """(vertices (V, 3), outward triangles (F, 3)) of the convex hull of points, or ValueError
    naming `where`: fewer than 4 points, a non-finite one, no volume, too many hull vertices."""
    from scipy.spatial import ConvexHull, QhullError

    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3 or len(p) < 4:
        raise ValueError(f"{where} must hold at least 4 vertices of 3 numbers, got shape "
                         f"{p.shape}")
    bad = np.flatnonzero(~np.all(np.isfinite(p), axis=1))
    if len(bad):
        raise ValueError(f"{where} has non-finite vertices (first: vertex {bad[0]}, "
                         f"{p[bad[0]].tolist()})")
    try:
        hull = ConvexHull(p)
    except QhullError:
        raise ValueError(f"{where}: the vertices span no volume (flat or degenerate)") from None
    if hull.volume < MIN_HULL_VOLUME:
        raise ValueError(f"{where}: the convex hull has no volume ({hull.volume:.3g} m³ < "
                         f"{MIN_HULL_VOLUME:g})")
    if len(hull.vertices) > MAX_HULL_VERTICES:
        raise ValueError(f"{where}: the convex hull has {len(hull.vertices)} vertices; at most "
                         f"{MAX_HULL_VERTICES} (split the mesh or simplify it)")
    index = np.full(len(p), -1)
    index[hull.vertices] = np.arange(len(hull.vertices))
    faces = index[hull.simplices]
    verts = p[hull.vertices]
    a, b, c = verts[faces[:, 0]], verts[faces[:, 1]], verts[faces[:, 2]]
    flip = np.einsum("fi,fi->f", np.cross(b - a, c - a), hull.equations[:, :3]) < 0
    faces[flip] = faces[flip][:, ::-1]
    return verts, faces


def read_obj(path) -> np.ndarray:
    """(V, 3) vertex positions of a Wavefront OBJ file (its `v` lines; faces are not needed:
    a part is the hull of its vertices). OSError or ValueError on a bad file."""
    verts = []
    with open(path, encoding="utf-8") as f:
        for line in f:
            if line.startswith("v "):
                verts.append([float(x) for x in line.split()[1:4]])
    if not verts or any(len(v) != 3 for v in verts):
        raise ValueError("no vertex lines of 3 numbers ('v x y z')")
    return np.asarray(verts, dtype=np.float64)


@dataclass(frozen=True, eq=False)
class Part:
    """One convex piece of an object, in the object frame: MJCF type and size, placement
    (pos, quat w-x-y-z), and for a mesh its hull (vertices in the part frame, outward faces)."""

    type: str
    size: tuple[float, ...] = ()
    pos: tuple[float, float, float] = (0.0, 0.0, 0.0)
    quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    vertices: np.ndarray | None = None
    faces: np.ndarray | None = None

    @staticmethod
    def mesh(points, pos=(0.0, 0.0, 0.0), quat=(1.0, 0.0, 0.0, 0.0), where="mesh") -> Part:
        """A mesh part: the convex hull of points (part frame, metres)."""
        verts, faces = convex_hull(points, where)
        return Part("mesh", (), tuple(map(float, pos)), tuple(map(float, quat)), verts, faces)

    @property
    def rot(self) -> np.ndarray:
        return quat_to_rot(self.quat)

    @property
    def radius(self) -> float:
        """Radius of the smallest sphere about the part's origin that holds it."""
        s = self.size
        if self.type == "mesh":
            return float(np.linalg.norm(self.vertices, axis=1).max())
        if self.type == "box":
            return float(np.linalg.norm(s))
        if self.type in ("sphere", "ellipsoid"):
            return float(max(s))
        return float(np.hypot(s[0], s[1]) if self.type == "cylinder" else s[0] + s[1])

    def support(self, u: np.ndarray) -> np.ndarray:
        """(D,) max of u·x over the part's points x (object frame) for unit directions u (D, 3):
        the support function, from which tops, widths and bounds follow exactly."""
        u = np.atleast_2d(u)
        v = u @ self.rot  # the directions in the part frame
        s = np.asarray(self.size, dtype=np.float64)
        if self.type == "mesh":
            h = (v @ self.vertices.T).max(axis=1)
        elif self.type == "box":
            h = np.abs(v) @ s
        elif self.type == "sphere":
            h = np.full(len(v), s[0])
        elif self.type == "ellipsoid":
            h = np.linalg.norm(v * s, axis=1)
        elif self.type == "cylinder":
            h = s[0] * np.hypot(v[:, 0], v[:, 1]) + s[1] * np.abs(v[:, 2])
        else:  # capsule
            h = s[0] + s[1] * np.abs(v[:, 2])
        return u @ np.asarray(self.pos) + h

    def planes(self) -> np.ndarray:
        """(F, 4) outward unit normals n and offsets b (n·x ≤ b inside), part frame, of a box or
        mesh part (the faces MuJoCo ray-casts)."""
        if self.type == "box":
            h = np.asarray(self.size, dtype=np.float64)
            eye = np.eye(3)
            return np.concatenate([np.c_[eye, h], np.c_[-eye, h]])
        v, f = self.vertices, self.faces
        n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        return np.c_[n, np.einsum("fi,fi->f", n, v[f[:, 0]])]

    def points(self, n: int = 16) -> np.ndarray:
        """Points of the part's surface in the object frame: a polytope's vertices exactly; for a
        curved part, rings of n points on its surface (a sampling, for pictures and bounds)."""
        s = self.size
        if self.type == "mesh":
            local = self.vertices
        elif self.type == "box":
            signs = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)])
            local = signs * np.asarray(s)
        else:
            a = np.linspace(0, 2 * np.pi, n, endpoint=False)
            ring = np.c_[np.cos(a), np.sin(a), np.zeros(n)]
            if self.type in ("sphere", "ellipsoid"):
                r = np.asarray(s * 3 if self.type == "sphere" else s)
                el = np.linspace(-np.pi / 2, np.pi / 2, n // 2 + 1)
                local = np.concatenate([np.c_[ring[:, :2] * np.cos(e), np.full(n, np.sin(e))]
                                        for e in el]) * r
            else:
                z = s[1] + (s[0] if self.type == "capsule" else 0)
                local = np.concatenate([ring * s[0] + [0, 0, -s[1]], ring * s[0] + [0, 0, s[1]],
                                        [[0, 0, -z], [0, 0, z]]])
        return local @ self.rot.T + np.asarray(self.pos)


@dataclass(frozen=True, eq=False)
class ObjectSpec:
    """A rigid object: its parts (object frame), colour (rgb in [0, 1]), density (kg/m³, None:
    the episode's block density, SimConfig.block_density, 500 kg/m³ for pine or beech toy
    blocks, randomised with the physics) and a name for records."""

    parts: tuple[Part, ...]
    rgb: tuple[float, float, float] = DEFAULT_RGB
    density: float | None = None
    name: str = ""

    @staticmethod
    def from_box(half_sizes, rgb=DEFAULT_RGB, name: str = "") -> ObjectSpec:
        """A format-1 block: one box part centred on the object frame."""
        return ObjectSpec((Part("box", tuple(map(float, half_sizes))),),
                          tuple(map(float, rgb)), None, name)

    @property
    def is_box(self) -> bool:
        """One box part at the object's origin, unrotated: what the analytic box camera casts."""
        p = self.parts[0]
        return (len(self.parts) == 1 and p.type == "box" and not any(p.pos)
                and p.quat == (1.0, 0.0, 0.0, 0.0))

    @property
    def half_sizes(self) -> np.ndarray:
        """(3,) half sizes of a box object (`is_box`)."""
        return np.asarray(self.parts[0].size, dtype=np.float64)

    @property
    def radius(self) -> float:
        """Radius of a sphere about the object's origin that holds every part."""
        return max(float(np.linalg.norm(p.pos)) + p.radius for p in self.parts)

    def support(self, u: np.ndarray) -> np.ndarray:
        """(D,) support function of the object's convex hull for unit directions u (D, 3),
        object frame."""
        return np.max([p.support(u) for p in self.parts], axis=0)

    def widths(self, rot: np.ndarray | None = None, yaws: np.ndarray = WIDTH_YAWS) -> np.ndarray:
        """(len(yaws),) width of the hull along each horizontal world direction, the object
        turned by rot (object → world; default: as described, z up)."""
        u = np.c_[np.cos(yaws), np.sin(yaws), np.zeros(len(yaws))]
        if rot is not None:
            u = u @ np.asarray(rot)  # world directions in the object frame
        return self.support(u) + self.support(-u)

    def narrowest_width(self, rot: np.ndarray | None = None) -> tuple[float, float]:
        """(width, yaw): the narrowest horizontal width over yaws in 1° steps, and its yaw."""
        w = self.widths(rot)
        i = int(np.argmin(w))
        return float(w[i]), float(WIDTH_YAWS[i])

    def extent_z(self, rot: np.ndarray) -> tuple[float, float]:
        """(lowest, highest) z of the hull relative to the origin, turned by rot."""
        up = np.asarray(rot)[2:3, :]  # world z in the object frame
        return float(-self.support(-up)[0]), float(self.support(up)[0])

    def to_dict(self, pose=None) -> dict:
        """The format-2 object dict of this object (meshes as inline hull vertices), with `pose`
        (7 numbers) if given: what a scene file or ClutterEnv.reset's objects option takes."""
        parts = []
        for p in self.parts:
            d = {"type": p.type}
            if p.type == "mesh":
                d["vertices"] = p.vertices.tolist()
            else:
                d["size"] = list(p.size)
            if any(p.pos):
                d["pos"] = list(p.pos)
            if p.quat != (1.0, 0.0, 0.0, 0.0):
                d["quat"] = list(p.quat)
            parts.append(d)
        out = {} if pose is None else {"pose": [float(x) for x in pose]}
        out.update({"rgb": list(self.rgb), "parts": parts})
        if self.density is not None:
            out["density"] = self.density
        if self.name:
            out["name"] = self.name
        return out

    def hull_points(self) -> np.ndarray:
        """(N, 3) points spanning the object's hull in its frame (vertices of polytope parts,
        rings on curved ones; see Part.points)."""
        return np.concatenate([p.points() for p in self.parts])


ROLLING_CLASS = "rolling"
"""MJCF default class of the parts that can roll (every type but box): condim 6, with
SimConfig.rolling_friction (sim.scene writes it inside the objects' class)."""


def part_xml(part: Part, name: str) -> tuple[str, str]:
    """(asset, geom) MJCF of one part: a mesh asset of the hull for a mesh part."""
    pos = " ".join(f"{x:.6g}" for x in part.pos)
    quat = " ".join(f"{x:.9g}" for x in part.quat)
    place = f' pos="{pos}" quat="{quat}"'
    if part.type != "mesh":
        size = " ".join(f"{x:.6g}" for x in part.size)
        return "", f'<geom name="{name}" type="{part.type}" size="{size}"{place}'
    vert = " ".join(f"{x:.9g}" for x in part.vertices.ravel())
    face = " ".join(str(int(i)) for i in part.faces.ravel())
    return (f'<mesh name="{name}" vertex="{vert}" face="{face}"/>',
            f'<geom name="{name}" type="mesh" mesh="{name}"{place}')


def body_xml(spec: ObjectSpec, name: str, pos, geom_class: str) -> tuple[str, str]:
    """(assets, body) MJCF of one object: a body with a freejoint named `name`, one geom per part
    (named name_j, class geom_class for a box and ROLLING_CLASS, nested in it, for any other
    part; the object's colour and density if it has its own)."""
    rgba = f'rgba="{spec.rgb[0]:.3f} {spec.rgb[1]:.3f} {spec.rgb[2]:.3f} 1"'
    dens = "" if spec.density is None else f' density="{spec.density:g}"'
    assets, geoms = [], []
    for j, part in enumerate(spec.parts):
        asset, geom = part_xml(part, f"{name}_{j}")
        assets.append(asset)
        cls = geom_class if part.type == "box" else ROLLING_CLASS
        geoms.append(f'{geom} class="{cls}" {rgba}{dens}/>')
    p = " ".join(f"{x:g}" for x in pos)
    return ("".join(assets),
            f'<body name="{name}" pos="{p}"><freejoint name="{name}"/>{"".join(geoms)}</body>')


# ------------------------------------------------------------------------- parsing
def _floats(d: dict, key: str, n: int | None, where: str) -> np.ndarray:
    try:
        v = np.asarray(d[key], dtype=np.float64)
    except (TypeError, ValueError):
        v = None
    if (v is None or v.ndim != 1 or (n is not None and len(v) != n) or len(v) == 0
            or not np.all(np.isfinite(v))):
        got = repr(d[key])
        got = got if len(got) <= 60 else got[:57] + "..."
        raise ValueError(f"{where}.{key} must be {n or 'some'} finite numbers, got {got}")
    return v


def _mesh_points(d: dict, base_dir, where: str) -> np.ndarray:
    """The vertices of a mesh part: an OBJ file relative to base_dir, or inline, scaled."""
    if ("file" in d) == ("vertices" in d):
        raise ValueError(f"{where}: a mesh part needs exactly one of 'file' or 'vertices'")
    if "file" in d:
        if not isinstance(d["file"], str) or not d["file"]:
            raise ValueError(f"{where}.file must be a path to an OBJ file")
        path = Path(base_dir or ".") / d["file"]
        try:
            pts = read_obj(path)
        except (OSError, UnicodeDecodeError, ValueError) as err:
            why = "not found" if isinstance(err, FileNotFoundError) else str(err).splitlines()[0]
            raise ValueError(f"{where}.file {str(path)!r} cannot be read: {why}") from None
    else:
        try:
            pts = np.asarray(d["vertices"], dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"{where}.vertices must be a list of [x, y, z]") from None
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"{where}.vertices must be a list of [x, y, z], got shape {pts.shape}")
    if "scale" in d:
        scale = _floats(d, "scale", 3, where)
        if np.any(scale <= 0):
            raise ValueError(f"{where}.scale must be 3 positive numbers")
        pts = pts * scale
    return pts


def _refuse_unknown(d: dict, keys, where: str) -> None:
    """ValueError naming the first field of d that is not one of keys."""
    unknown = sorted(set(d) - set(keys))
    if unknown:
        raise ValueError(f"{where}: unknown field {unknown[0]!r}; the fields are "
                         f"{', '.join(keys)}")


def parse_part(d, base_dir, where: str) -> Part:
    """One part dict of scene format 2 (see parse_object)."""
    if not isinstance(d, dict):
        raise ValueError(f"{where} must be an object with type and size (or a mesh)")
    _refuse_unknown(d, PART_KEYS, where)
    kind = d.get("type")
    if kind not in PART_TYPES:
        raise ValueError(f"{where}.type must be one of {', '.join(PART_TYPES)}, got {kind!r}")
    pos = tuple(_floats(d, "pos", 3, where)) if "pos" in d else (0.0, 0.0, 0.0)
    quat = (1.0, 0.0, 0.0, 0.0)
    if "quat" in d:
        q = _floats(d, "quat", 4, where)
        if abs(np.linalg.norm(q) - 1) > 1e-3:
            raise ValueError(f"{where}.quat must be a unit quaternion [w, x, y, z]")
        quat = tuple(q / np.linalg.norm(q))
    if kind == "mesh":
        for key in ("size",):
            if key in d:
                raise ValueError(f"{where}.{key}: a mesh part has no size (use scale)")
        return Part.mesh(_mesh_points(d, base_dir, where), pos, quat, where=f"{where} mesh")
    for key in ("file", "vertices", "scale"):
        if key in d:
            raise ValueError(f"{where}.{key}: only a mesh part has {key}")
    if "size" not in d:
        raise ValueError(f"{where}: missing field 'size'")
    n = SIZE_LENGTHS[kind]
    size = _floats(d, "size", None, where)
    if len(size) != n:
        raise ValueError(f"{where}.size of a {kind} must be {n} number(s) (MJCF's size), got "
                         f"{len(size)}")
    if np.any(size <= 0):
        raise ValueError(f"{where}.size must be positive, got {size.tolist()}")
    return Part(kind, tuple(map(float, size)), tuple(map(float, pos)), tuple(map(float, quat)))


def parse_pose(d: dict, where: str) -> np.ndarray:
    """(7,) pose [x, y, z, qw, qx, qy, qz] of an object dict, the quaternion of unit norm."""
    if not isinstance(d, dict) or "pose" not in d:
        raise ValueError(f"{where}: missing field 'pose'")
    p = _floats(d, "pose", 7, where)
    if abs(np.linalg.norm(p[3:]) - 1) > 1e-3:
        raise ValueError(f"{where}.pose quaternion must have unit norm")
    return p


def parse_object(d, base_dir=None, where: str = "object", sim: SimConfig | None = None
                 ) -> ObjectSpec:
    """ObjectSpec of one format-2 object dict (parts, rgb, density, name; mesh files relative to
    base_dir), or a one-line ValueError naming `where` and the field. The object must fit the
    open gripper one way: its narrowest horizontal width over yaws (1° steps, as described in
    its frame, z up) below sim.gripper.max_opening."""
    if not isinstance(d, dict):
        raise ValueError(f"{where} must be an object with pose and parts")
    _refuse_unknown(d, OBJECT_KEYS, where)
    parts = d.get("parts")
    if not isinstance(parts, list) or not parts:
        raise ValueError(f"{where}.parts must be a non-empty list of parts")
    spec_parts = tuple(parse_part(p, base_dir, f"{where}.parts[{j}]") for j, p in enumerate(parts))
    rgb = DEFAULT_RGB
    if "rgb" in d:
        c = _floats(d, "rgb", 3, where)
        if np.any(c < 0) or np.any(c > 1):
            raise ValueError(f"{where}.rgb must be 3 numbers in [0, 1]")
        rgb = tuple(map(float, c))
    density = None
    if "density" in d:
        density = _floats({"density": [d["density"]]}, "density", 1, where)[0]
        if density <= 0:
            raise ValueError(f"{where}.density must be positive (kg/m³)")
        density = float(density)
    name = d.get("name", "")
    if not isinstance(name, str):
        raise ValueError(f"{where}.name must be a string")
    spec = ObjectSpec(spec_parts, rgb, density, name)
    opening = (sim or SimConfig()).gripper.max_opening
    width, _ = spec.narrowest_width()
    if width >= opening:
        raise ValueError(f"{where}.parts: the object is {width:.4f} m wide at its narrowest "
                         f"yaw, wider than the {opening:g} m opening: no grasp could hold it")
    return spec


__all__ = ["DEFAULT_RGB", "ObjectSpec", "Part", "body_xml", "convex_hull", "parse_object",
           "parse_part", "parse_pose", "quat_to_rot", "read_obj"]
