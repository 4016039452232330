"""Commands about the simulator itself:

    pushgrasp scenes     top views of one scene family at a few seeds (for the README)
    pushgrasp benchmark  simulator speed for several block counts
"""

from __future__ import annotations

from pushgrasp.cli.common import _check_objects, _parse_floats, _parse_ints
from pushgrasp.config import SCENE_FAMILIES, ConfigError


def cmd_scenes(args) -> int:
    """Top views of one scene family at a few seeds, for the README."""
    from pushgrasp.eval import viz

    seeds = [int(s) for s in _parse_floats(args.seeds, "--seeds")]
    print(viz.family_strip(args.family, seeds, args.out))
    return 0


def cmd_benchmark(args) -> int:
    from pushgrasp.eval import benchmark
    from pushgrasp.eval.evaluate import write_json

    counts = tuple(_parse_ints(args.objects, "--objects"))
    for c in counts:
        _check_objects(c)
    if args.repeats <= 0:
        raise ConfigError(f"--repeats must be positive, got {args.repeats}")
    result = benchmark.run(counts, repeats=args.repeats)
    for row in result["scaling"]:
        print(f"{row['num_objects']:3d} blocks: heightmap {row['ms_per_heightmap']:.2f} ms, "
              f"grasp {row['ms_per_grasp']:.1f} ms, push {row['ms_per_push']:.1f} ms, "
              f"reset {row['s_per_reset']:.3f} s")
    for row in result["objects"]:
        print(f"{row['num_objects']} objects of {row['parts_per_object']} parts: heightmap "
              f"{row['ms_per_heightmap_parts']:.2f} ms (box path, as many blocks: "
              f"{row['ms_per_heightmap_boxes']:.2f} ms), top view "
              f"{row['ms_per_top_view_parts']:.2f} ms, 640 × 480 depth "
              f"{row['ms_per_depth_image_parts']:.1f} ms (box path "
              f"{row['ms_per_depth_image_boxes']:.1f} ms)")
    if args.out:
        write_json(result, args.out)
        print(f"wrote {args.out}")
    return 0


def cmd_import_mesh(args) -> int:
    from pushgrasp.sim.mesh_import import import_mesh

    rgb = None
    if args.rgb:
        rgb = [float(v) for v in args.rgb.split(",")]
        if len(rgb) != 3 or not all(0 <= v <= 1 for v in rgb):
            raise ValueError(f"--rgb must be three numbers in [0, 1], got {args.rgb!r}")
    print(f"splitting {args.mesh} into convex parts (CoACD) …", flush=True)
    r = import_mesh(args.mesh, args.out, scale=args.scale, fit_width=args.fit_width,
                    name=args.name, rgb=rgb, density=args.density, threshold=args.threshold,
                    max_parts=args.max_parts)
    ex = " × ".join(f"{100 * e:.1f}" for e in r.extent)
    print(f"{len(r.part_files)} convex parts, {ex} cm (scale {r.scale:g})")
    print(f"wrote {r.scene_file} (try: pushgrasp demo --scene {r.scene_file})")
    return 0


def add_commands(sub) -> None:
    p = sub.add_parser("scenes", help="pictures of a scene family: top views of a few seeds")
    p.add_argument("--family", required=True, choices=SCENE_FAMILIES)
    p.add_argument("--seeds", default="1000000,1000001,1000002,1000003",
                   help="comma-separated scene seeds (default: the first four test seeds)")
    p.add_argument("--out", required=True, help="PNG file")
    p.set_defaults(func=cmd_scenes)

    p = sub.add_parser("benchmark", help="simulator speed for several block counts")
    p.add_argument("--objects", default="10,25,50", help="comma-separated block counts")
    p.add_argument("--repeats", type=int, default=10, help="timed repeats per count")
    p.add_argument("--out", metavar="FILE.json", help="strict JSON file of the measurements")
    p.set_defaults(func=cmd_benchmark)

    p = sub.add_parser("import-mesh", help="a mesh file (OBJ, STL, …) as a format-2 object: "
                                           "convex parts by CoACD, scaled, centred, checked")
    p.add_argument("mesh", help="the mesh file (z up)")
    p.add_argument("--out", required=True, metavar="DIR",
                   help="folder for NAME.json and meshes/ (created)")
    size = p.add_mutually_exclusive_group()
    size.add_argument("--scale", type=float, default=1.0,
                      help="metres per file unit (default 1; 0.001 for millimetres)")
    size.add_argument("--fit-width", type=float, metavar="M",
                      help="scale so that the narrowest horizontal width is M metres")
    p.add_argument("--name", help="object and file name (default: the mesh file's stem)")
    p.add_argument("--rgb", metavar="R,G,B", help="colour, three numbers in [0, 1]")
    p.add_argument("--density", type=float, help="kg/m³ (default: the episode's block density)")
    from pushgrasp.sim.mesh_import import CONCAVITY_THRESHOLD, MAX_PARTS

    p.add_argument("--threshold", type=float, default=CONCAVITY_THRESHOLD,
                   help="CoACD concavity threshold (default %(default)s; lower: more parts)")
    p.add_argument("--max-parts", type=int, default=MAX_PARTS, help="at most this many parts")
    p.set_defaults(func=cmd_import_mesh)
