"""Rebuild VPG's 11 simulated test cases as format-2 scene files in src/pushgrasp/scenes/vpg_cases.

    python scripts/build_vpg_cases.py      # rewrites the 11 files; rerunning gives identical files

Facts (docs/objects.md has the links): VPG's case files, simulation/test-cases/test-10-obj-NN.txt
in andyzeng/visual-pushing-grasping, give one line per block: the mesh (objects/blocks/ID.obj),
its colour, its position in V-REP's world (m) and its orientation as V-REP Euler angles (a, b, g),
whose rotation is Rx(a) Ry(b) Rz(g) (VPG's robot.py inverts this convention for its camera).
Each file loads ten blocks, but only those whose centre lies in VPG's workspace (x in
[-0.724, -0.276], y in [-0.224, 0.224]) belong to the case: the others were parked beside the
table's workspace (at least 9 cm outside it) or fell off (z far below 0). The table below is
those lines, rounded (position 0.01 mm, angles 1e-4 rad).

V-REP re-frames an imported mesh at the centre of its bounding box with its own choice of axes;
`FRAME` is, per mesh, the rotation from our shape's frame to V-REP's, found by matching every
recorded height to the shape's half height (1 mm of contact gap) and, where symmetry left it
open, by the cases themselves (two arches on their sides facing each other around a standing
cylinder in case 00, a cylinder lying in an upturned arch in case 09).

The case centre (VPG's workspace centre, x = -0.5, y = 0) maps to our origin at the same scale.
Our shapes have sharp edges where VPG's meshes have 2 mm bevels, so each object is then raised,
in the order VPG stacked them, until it clears the table and every object placed before it by
`GAP`; the simulator settles them.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from scipy.optimize import linprog
from scipy.spatial import ConvexHull

from pushgrasp.sim import shapes
from pushgrasp.sim.part_points import matrix_to_quat, part_points

OUT = Path(__file__).resolve().parents[1] / "src" / "pushgrasp" / "scenes" / "vpg_cases"
VPG_CENTRE = np.array([-0.5, 0.0, 0.0])
VPG_WORKSPACE = ((-0.724, -0.276), (-0.224, 0.224))
GAP = 0.001
"""Clearance (m) kept under and between objects when they are placed."""
STACKED = 0.005
"""A block whose recorded bottom is this high (m) or more was stacked on another by VPG."""
SLIDE = 0.0002
"""Step (m) by which a block is slid or raised until it clears the others."""

# mesh id -> (shape kind, exact dimensions in m, as shapes.py's builders take them)
BLOCKS = {
    0: ("prism", (0.10, 0.05, 0.05)),  # right-angled apex: base 10, height 5, depth 5 cm
    1: ("arch", (0.10, 0.05, 0.05, 0.05, 0.025)),  # hollow: a 2.5 cm radius half-disc in VPG
    2: ("slab", (0.05, 0.025)),
    3: ("brick", (0.10, 0.05, 0.025)),  # in VPG's mesh set, in none of the cases
    4: ("cube", (0.05,)),
    6: ("bar", (0.10, 0.05, 0.05)),
    7: ("half_cylinder", (0.025, 0.05)),
    8: ("cylinder", (0.0224, 0.05)),
}
_Y90 = [[0, 0, 1], [0, 1, 0], [-1, 0, 0]]
FRAME = {  # mesh id -> rotation taking our shape's frame to V-REP's frame of that mesh
    0: _Y90, 1: _Y90, 2: _Y90, 3: np.eye(3), 4: np.eye(3),
    6: [[0, 0, -1], [0, 1, 0], [1, 0, 0]],
    7: [[0, 0, 1], [1, 0, 0], [0, 1, 0]],
    8: [[0, 0, 1], [1, 0, 0], [0, 1, 0]],
}
CASES = {  # case -> lines: mesh id, x, y, z (m), a, b, g (rad); colours: the palette in line order
    "00": """
        0 -0.86400 -0.19938 0.02526 -1.5757 -0.0467 -1.5626
        4 -0.63979 0.12277 0.02599 -1.5746 -1.0274 3.1371
        8 -0.50389 -0.01674 0.02600 1.5698 -0.5015 -1.5711
        7 -0.89612 0.20195 0.01334 1.5727 1.2993 -1.6704
        1 -0.51591 0.00770 0.02599 -1.5708 1.0842 -3.1415
        1 -0.49259 -0.03888 0.02599 -1.5703 1.0850 -0.0007
        2 -0.59960 -0.40072 0.02600 3.1413 0.0000 3.0876
        6 -0.69375 -0.31933 -726.58 -2.5458 -0.7160 0.1355
        0 -0.69876 0.44387 0.01916 -0.1408 0.7754 0.1984
        6 -0.89130 -0.05488 0.02600 -1.5705 0.6252 3.1415
    """,
    "01": """
        0 -0.89388 0.34635 0.02526 -1.5775 -0.1119 -1.5597
        4 -0.43489 0.12627 0.02597 1.5786 -1.0696 0.0050
        8 -0.84102 -0.05341 0.02332 0.5199 -1.5444 -1.0507
        7 -0.88365 0.14385 0.01338 -1.5741 0.3842 -1.5694
        1 -0.48948 -0.09994 0.02599 -1.5704 0.8460 -1.5711
        1 -0.52390 -0.06071 0.02599 -1.5704 0.8460 -1.5711
        2 -0.87535 -0.19549 0.01350 -1.5703 -1.4177 -1.5703
        6 -0.55946 -0.02273 0.02600 1.5708 -0.8460 -1.5707
        0 -0.90678 0.01149 0.01916 -0.2822 0.7433 0.4033
        6 -0.59399 0.01616 0.02600 -1.5707 0.8461 -3.1416
    """,
    "02": """
        0 -0.47685 -0.04529 0.02600 -1.5709 -0.4091 -0.0013
        4 -0.44997 0.07510 0.02588 -1.5702 -0.5433 1.5752
        8 -0.87165 0.08258 0.02337 -0.2168 0.5332 -1.1558
        7 -0.87166 -0.12143 0.01345 -1.5708 1.0697 1.6562
        1 -0.92769 0.23766 0.02600 1.5659 1.2225 0.0040
        1 -0.76350 0.40700 0.02600 -1.5706 -1.1622 1.5709
        2 -0.72291 -0.39356 0.02600 3.1414 0.0002 2.5465
        6 -1.03764 -0.24886 -381.46 -0.1407 0.9718 -3.1289
        0 -0.52418 -0.06404 0.02600 1.5709 0.4046 3.1403
        6 -0.91050 0.02108 0.02600 1.5725 1.5633 -1.5724
    """,
    "03": """
        0 -0.45053 0.02178 0.02600 1.5709 0.7020 3.1402
        4 -0.39651 -0.11428 0.02599 1.5863 -1.5197 0.0152
        8 -0.66421 0.40904 0.02330 0.4260 -0.6658 -0.9378
        7 -0.72463 0.32616 0.01329 -1.5732 -0.3266 -1.5696
        1 -0.93326 0.00176 0.02599 1.5701 1.1520 1.5714
        1 -0.88389 0.16703 0.02600 -1.5707 -0.3358 1.5708
        2 -0.91075 0.32573 0.01349 1.5708 -0.6863 -1.5708
        6 -0.49757 0.00119 0.02600 1.5708 -0.0834 -1.5707
        0 -0.45375 -0.01725 0.02599 -1.5707 0.8672 3.1403
        6 -0.54946 0.00554 0.02600 -1.5707 0.0830 -3.1415
    """,
    "04": """
        0 -0.90342 -0.07592 0.02526 -1.5776 -0.2295 -1.5605
        4 -0.60971 -0.12787 0.02596 1.5709 -1.0050 0.0004
        8 -0.91033 0.23325 0.02337 2.7746 -0.0032 -3.1236
        7 -0.88139 0.03423 0.01324 -1.5790 1.2776 -1.5639
        1 -0.56580 0.06243 0.02597 1.5701 -0.7883 3.1413
        1 -0.44519 -0.10755 0.02600 -1.5707 -0.1784 -3.1414
        2 -0.86577 0.14617 0.01349 1.5709 -0.9894 -1.5704
        6 -0.60317 0.09900 0.02600 -1.5708 0.7886 1.5710
        0 -0.89948 -0.17401 0.01916 -0.5143 0.6229 0.7680
        6 -0.39390 -0.09854 0.02600 1.5707 0.1780 0.0001
    """,
    "05": """
        0 -0.62977 -0.37418 0.02526 -1.5776 -0.2264 -1.5604
        4 -0.52843 -0.07465 0.02598 1.5712 -1.0603 0.0028
        8 -0.48074 -0.05282 0.02599 1.5707 0.1509 1.5704
        7 -0.54864 -0.04070 0.02597 -3.1410 0.0009 -2.0840
        1 -0.80361 0.41762 0.02599 1.5701 1.2010 1.5714
        1 -0.95774 0.18720 0.02599 -1.5699 1.2790 -1.5717
        2 -0.49693 -0.01957 0.02600 1.5706 -1.1172 -0.0003
        6 -0.90368 -0.15033 -378.66 3.1037 0.5985 -0.0706
        0 -0.56118 -0.01026 0.02600 1.5710 1.1609 3.1401
        6 -0.39205 -0.12751 0.02598 -1.5707 0.8253 -3.1415
    """,
    "06": """
        0 -0.59808 0.01577 0.02526 -1.6226 1.4421 -1.5075
        4 -0.45355 0.10772 0.02599 1.5702 -0.8976 0.0001
        8 -0.72856 0.43617 0.02338 -2.1974 0.8249 0.4887
        7 -0.89936 0.25973 0.01323 -1.5696 0.1620 1.6482
        1 -0.90726 -0.09942 0.02600 1.5684 0.2930 0.0013
        1 -0.75874 -0.41273 0.02600 -1.5706 1.2355 1.5705
        2 -0.64256 0.38566 0.01350 1.5708 -0.9814 1.5708
        6 -1.29603 0.28064 -1000.14 1.0750 -0.9543 2.3886
        0 -0.59144 -0.03659 0.02526 1.6183 -1.4302 1.6297
        6 -0.88145 0.07143 0.02600 -1.5707 -0.0060 -3.1415
    """,
    "07": """
        0 -0.88852 -0.07546 0.02526 -1.5776 -0.2359 -1.5605
        4 -0.51411 -0.05489 0.02598 1.5720 -0.9766 0.0033
        8 -0.37043 -0.39027 0.02339 -2.4092 0.6949 0.6187
        7 -0.49594 0.35929 0.01328 -1.5675 0.9573 -1.5733
        1 -0.45754 -0.04553 0.02594 1.5694 0.5950 -1.5699
        1 -0.50591 -0.11474 0.02599 -1.5704 0.9524 -0.0017
        2 -0.66204 -0.12939 0.02599 -3.1416 0.0003 1.4838
        6 -0.57100 -0.06554 0.02600 1.5708 0.6089 -1.5708
        0 -0.88330 0.14247 0.01916 -0.0652 0.7833 0.0908
        6 -0.52385 0.00255 0.02600 -1.5708 0.9545 1.5709
    """,
    "08": """
        0 -0.54588 -0.02008 0.02600 -1.5726 -1.5117 -0.0031
        4 -0.61662 0.14167 0.02598 1.5790 -1.3214 0.0068
        8 -0.89929 0.24662 0.02337 3.1295 -0.0186 1.1003
        7 -0.92936 0.11380 0.01345 -1.5707 1.1970 1.6567
        1 -0.54300 0.00767 0.02599 1.5708 1.5054 -0.0000
        1 -0.54617 -0.15006 0.02598 1.5616 1.5478 -3.1335
        2 -0.88926 -0.00976 0.01350 -1.5704 0.7727 1.5710
        6 -0.54618 -0.07148 0.02600 -1.5710 -1.5108 1.5706
        0 -0.54645 -0.12287 0.02600 1.5724 1.5108 3.1388
        6 -0.96928 0.01826 0.02600 -1.5708 0.3076 1.5709
    """,
    "09": """
        0 -0.44846 -0.07399 0.02600 -1.5710 1.1538 -0.0011
        4 -0.68999 -0.43715 0.02586 -1.5599 -1.4766 1.5875
        8 -0.47009 -0.01934 0.05053 -0.0214 0.0470 1.9886
        7 -0.90339 0.29861 0.01339 1.5683 -0.6659 -1.5368
        1 -0.49911 0.02359 0.02595 -1.5708 1.0476 -3.1413
        1 -0.46691 -0.02605 0.02599 -1.5706 1.1544 1.5706
        2 -0.37748 0.07194 0.02600 3.1413 0.0001 2.8263
        6 -0.62606 -0.16560 -686.33 -0.7580 0.1374 -2.3655
        0 -0.89189 -0.19357 0.01916 0.2240 0.7594 -0.3209
        6 -0.89628 0.11830 0.02600 -1.5701 0.4626 3.1405
    """,
    "10": """
        0 -0.48506 -0.00225 0.02600 -1.5709 -0.2411 -0.0013
        4 -0.88226 0.12642 0.02598 1.5738 -0.6824 0.0009
        8 -0.88614 -0.19008 0.02330 -0.6189 1.1167 -0.9005
        7 -0.87204 0.00289 0.01345 -1.5709 1.1058 1.6559
        1 -0.91337 0.36989 0.02597 1.5718 1.4474 -0.0006
        1 -0.69657 -0.37902 0.02600 1.5704 -1.3487 -1.5712
        2 -0.61225 -0.15856 0.02600 -3.1405 0.0006 2.4865
        6 -0.91707 -0.12035 0.02597 -1.5714 -1.2264 -0.0014
        0 -0.58528 -0.02470 0.02600 -1.5707 -0.2377 3.1403
        6 -0.53467 -0.01558 0.02600 1.5708 0.2389 -1.5708
    """,
}
DESCRIPTIONS = {
    "00": "two arches on their sides face to face around a standing cylinder, and a cube",
}


def euler_matrix(a: float, b: float, g: float) -> np.ndarray:
    """V-REP's Euler angles as a rotation matrix: Rx(a) Ry(b) Rz(g)."""
    ca, sa, cb, sb, cg, sg = np.cos(a), np.sin(a), np.cos(b), np.sin(b), np.cos(g), np.sin(g)
    rx = np.array([[1, 0, 0], [0, ca, -sa], [0, sa, ca]])
    ry = np.array([[cb, 0, sb], [0, 1, 0], [-sb, 0, cb]])
    rz = np.array([[cg, -sg, 0], [sg, cg, 0], [0, 0, 1]])
    return rx @ ry @ rz


def case_lines(case: str) -> list[tuple]:
    """The case's lines whose block lies in VPG's workspace, with their colour index."""
    (x0, x1), (y0, y1) = VPG_WORKSPACE
    out = []
    for i, line in enumerate(CASES[case].strip().splitlines()):
        mesh, *nums = line.split()
        if True:
            x, y, z = map(float, nums[:3])
            if x0 <= x <= x1 and y0 <= y <= y1 and z > 0:
                out.append((int(mesh), i, np.array([x, y, z]), tuple(map(float, nums[3:]))))
    return out


def hull_depth(a: np.ndarray, b: np.ndarray) -> float:
    """How deep two convex hulls of points overlap (m): the largest t such that one point lies at
    least t inside every face of both; negative when they are apart (about half the gap)."""
    eq = np.concatenate([ConvexHull(a).equations, ConvexHull(b).equations])
    res = linprog(c=[0, 0, 0, -1], A_ub=np.c_[eq[:, :3], np.ones(len(eq))], b_ub=-eq[:, 3],
                  bounds=[(None, None)] * 3 + [(None, 1.0)], method="highs")
    return float(-res.fun)


def world_parts(obj: dict, rot: np.ndarray, pos: np.ndarray) -> list[np.ndarray]:
    return [part_points(p) @ rot.T + pos for p in obj["parts"]]


def _clashes(parts: list[np.ndarray], placed: list[tuple]) -> list[np.ndarray]:
    """Centres of the placed objects that some part comes closer to than GAP."""
    return [centre for centre, other in placed
            if any(hull_depth(p, q) > -GAP / 2 for p in parts for q in other)]


def place(objects: list[tuple]) -> list[np.ndarray]:
    """Final centres. Lowest recorded first, each object clears the table by GAP; one that
    stood on the table and comes within GAP of an object placed before it is slid apart from it
    (our sharp edges against VPG's bevels), one VPG stacked is raised."""
    bottom = [min(p[:, 2].min() for p in world_parts(*o)) for o in objects]
    placed, centres = [], [None] * len(objects)
    for i in sorted(range(len(objects)), key=lambda i: bottom[i]):
        obj, rot, pos = objects[i]
        pos = pos + (0.0, 0.0, GAP - bottom[i]) if bottom[i] < GAP else pos.copy()
        while clash := _clashes(world_parts(obj, rot, pos), placed):
            if bottom[i] < STACKED:
                away = pos[:2] - np.mean(clash, axis=0)[:2]
                pos[:2] += SLIDE * away / np.linalg.norm(away)
            else:
                pos[2] += SLIDE
        placed.append((pos, world_parts(obj, rot, pos)))
        centres[i] = pos
    return centres


def build_case(case: str) -> dict:
    """The format-2 scene of one VPG case."""
    objects = []
    for mesh, colour, pos, euler in case_lines(case):
        kind, dims = BLOCKS[mesh]
        obj = shapes.BUILDERS[kind](*dims, rgb=shapes.PALETTE[colour])
        rot = euler_matrix(*euler) @ np.asarray(FRAME[mesh], dtype=np.float64)
        objects.append((obj, rot, pos - VPG_CENTRE))
    entries = []
    for (obj, rot, _), centre in zip(objects, place(objects)):
        pose = [round(float(v), 5) for v in (*centre, *matrix_to_quat(rot))]
        entries.append({"pose": pose, **obj})
    kinds = ", ".join(BLOCKS[m][0] for m, *_ in case_lines(case))
    return {"format": 2, "name": f"vpg_case_{case}",
            "description": DESCRIPTIONS.get(case, f"VPG test case {case}: {kinds}"),
            "objects": entries}


def main() -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    for case in CASES:
        scene = build_case(case)
        path = OUT / f"{scene['name']}.json"
        path.write_text(json.dumps(scene, indent=1) + "\n")
        print(f"{path.name}: {len(scene['objects'])} objects")


if __name__ == "__main__":
    main()
