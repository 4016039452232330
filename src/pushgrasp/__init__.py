"""pushgrasp: dual-branch grasping and Stackelberg pushing in cluttered MuJoCo scenes."""

from gymnasium.envs.registration import register

from pushgrasp.robot import load_policy  # noqa: F401  (the Policy API for robot code)

__version__ = "0.1.0"

register(id="pushgrasp/Clutter-v1", entry_point="pushgrasp.env:ClutterEnv")
# One id per scene family (pushgrasp.sim.families); Clutter-v1 is the pile family. The version
# history is in ClutterEnv's docstring (v1: the contact physics of a real gripper).
# Shapes-v1: VPG's toy shapes; Novel-v1: novel training objects; NovelHeldout-v1: the held-out
# novel objects (evaluation only). These three hold 12 objects unless num_objects is given.
# ShapeClusters-v1: VPG-case-like clusters of toy shapes (at most 8 objects).
for _id, _family in (("Pile", "pile"), ("Dense", "dense"), ("Packed", "packed"),
                     ("Tight", "tight"), ("Mixture", "mixture"), ("Shapes", "shapes"),
                     ("Novel", "novel"), ("NovelHeldout", "novel-heldout"),
                     ("ShapeClusters", "shape-clusters")):
    register(id=f"pushgrasp/{_id}-v1", entry_point="pushgrasp.env:make_family_env",
             kwargs={"family": _family})
