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
