"""pushgrasp: dual-branch grasping and Stackelberg pushing in cluttered MuJoCo scenes."""

from gymnasium.envs.registration import register

from pushgrasp.robot import load_policy  # noqa: F401  (the Policy API for robot code)

__version__ = "0.1.0"

register(id="pushgrasp/Clutter-v1", entry_point="pushgrasp.env:ClutterEnv")
# One id per scene family (pushgrasp.sim.families); Clutter-v1 is the pile family. The version
# history is in ClutterEnv's docstring (v1: the contact physics of a real gripper).
for _family in ("Pile", "Dense", "Packed", "Tight", "Mixture"):
    register(id=f"pushgrasp/{_family}-v1", entry_point="pushgrasp.env:make_family_env",
             kwargs={"family": _family.lower()})
