"""pushgrasp: dual-branch grasping and Stackelberg pushing in cluttered MuJoCo scenes."""

from gymnasium.envs.registration import register

__version__ = "0.1.0"

register(id="pushgrasp/Clutter-v0", entry_point="pushgrasp.env:ClutterEnv")
# One id per scene family (pushgrasp.sim.families); Clutter-v0 is the pile family.
for _family in ("Pile", "Dense", "Packed", "Mixture"):
    register(id=f"pushgrasp/{_family}-v0", entry_point="pushgrasp.env:make_family_env",
             kwargs={"family": _family.lower()})


def load_policy(name: str | None = None, threshold: float | None = 0.7, weights=None, **kwargs):
    """A shipped policy for robot code (see pushgrasp.robot; by default ``full-camera``, trained
    on the noisy simulated depth camera): ``decide(heightmap)`` → Decision with a world-frame
    grasp or push, ``report(success)`` after a grasp."""
    from pushgrasp.robot import CAMERA_POLICY
    from pushgrasp.robot import load_policy as _load

    return _load(name or CAMERA_POLICY, threshold=threshold, weights=weights, **kwargs)
