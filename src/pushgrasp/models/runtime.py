"""How the grasp agent's networks run at decision time: PyTorch, or ONNX Runtime for frozen weights.

Both backends take and return numpy arrays with one interface (``position``, ``actor``,
``critic_q``), so the agent's decision code does not know which one runs.

* :class:`TorchGraspRuntime` calls the live modules. Training uses it: the networks change
  between decisions.
* :class:`OnnxGraspRuntime` exports the three networks once to ONNX and runs them in ONNX Runtime
  on one thread. Shipped policies use it. For these small convolutions it is 2–8× faster than
  eager PyTorch on one CPU thread (``pushgrasp latency`` measures it). It agrees with PyTorch to
  about 1e-7, so the decisions are the same (``scripts/compare_rows.py``).

Export takes a few seconds, so each exported graph is cached on disk under
``$PUSHGRASP_CACHE`` (default ``~/.cache/pushgrasp``), keyed by the SHA-256 of the weights and the
input size. A cache that cannot be written is skipped, and the graph is kept in memory.
"""

from __future__ import annotations

import hashlib
import io
import os
import warnings
from pathlib import Path

import numpy as np
import torch

from pushgrasp.config import PATCH_SIZE
from pushgrasp.models.grasp import GraspNets

RUNTIMES = ("torch", "onnx")
"""The decision-time backends (DualBranchGraspPolicy's ``runtime``)."""


class TorchGraspRuntime:
    """The live PyTorch modules (inputs already normalized, see models.grasp.normalize_heights)."""

    def __init__(self, nets: GraspNets):
        self.nets = nets

    @torch.inference_mode()
    def position(self, hm: np.ndarray) -> np.ndarray:
        """(H, W) normalized heights → (H, W) position scores."""
        return self.nets.position(torch.from_numpy(hm)[None, None])[0].numpy()

    @torch.inference_mode()
    def actor(self, patch: np.ndarray) -> np.ndarray:
        """(24, 24) normalized patch → float64 (2,) angle code [sin2θ, cos2θ]."""
        return self.nets.actor(torch.from_numpy(patch)[None, None])[0].numpy().astype(np.float64)

    @torch.inference_mode()
    def critic_q(self, patch: np.ndarray, code: np.ndarray) -> float:
        """min(Q1, Q2) of the grasp with angle code on the normalized patch."""
        c = torch.as_tensor(code, dtype=torch.float32)[None]
        return float(self.nets.critic.q(torch.from_numpy(patch)[None, None], c)[0])


class _TwinMinimum(torch.nn.Module):
    """The critic's min(Q1, Q2) as one module, so it exports as one graph."""

    def __init__(self, critic):
        super().__init__()
        self.critic = critic

    def forward(self, patch, code):
        return self.critic.q(patch, code)


def cache_dir() -> Path:
    return Path(os.environ.get("PUSHGRASP_CACHE", Path.home() / ".cache" / "pushgrasp")) / "onnx"


def weights_digest(nets: GraspNets) -> str:
    """SHA-256 of the networks' state dict (names, shapes and values)."""
    h = hashlib.sha256()
    for name, t in nets.state_dict().items():
        h.update(name.encode())
        h.update(str(tuple(t.shape)).encode())
        h.update(t.detach().contiguous().numpy().tobytes())
    return h.hexdigest()


def _export(module, args, names) -> bytes:
    buf = io.BytesIO()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        torch.onnx.export(module, args, buf, input_names=list(names), dynamo=False)
    return buf.getvalue()


def _graph(key: str, module, args, names) -> bytes:
    """The ONNX graph of module, from the disk cache if there (exported and stored if not)."""
    path = cache_dir() / f"{key}.onnx"
    if path.is_file():
        return path.read_bytes()
    graph = _export(module, args, names)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_bytes(graph)
        tmp.replace(path)
    except OSError:
        pass  # a read-only home: the graph is only kept in memory
    return graph


class OnnxGraspRuntime:
    """The position branch and the critic, frozen as they are now, in ONNX Runtime on one thread.

    The angle actor stays in PyTorch, traced (the same kernels without Python between them; equal
    to the module bit for bit, tested). Its θ is executed as it is, and a pile's physics turns
    even a 1e-7 rad difference (ONNX Runtime's rounding) into another episode: with the actor in
    ONNX Runtime, 13 of 20 pile test episodes ended differently, with the same decisions to 1e-6.
    The position scores only pick an argmax, and Q is only compared with τ, so their rounding
    changes nothing unless two values tie to 1e-7."""

    def __init__(self, nets: GraspNets, heightmap_size: int):
        import onnxruntime as ort

        nets = nets.eval()
        digest = weights_digest(nets)[:32]
        n = int(heightmap_size)
        hm = torch.zeros(1, 1, n, n)
        patch = torch.zeros(1, 1, PATCH_SIZE, PATCH_SIZE)
        code = torch.zeros(1, 2)
        options = ort.SessionOptions()
        options.intra_op_num_threads = 1
        options.inter_op_num_threads = 1
        options.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
        options.log_severity_level = 3

        def session(name, module, args, names):
            graph = _graph(f"{digest}-{name}-{n}", module, args, names)
            return ort.InferenceSession(graph, options, providers=["CPUExecutionProvider"])

        with torch.no_grad():
            self._position = session("position", nets.position, (hm,), ("hm",))
            self._critic = session("critic", _TwinMinimum(nets.critic), (patch, code),
                                   ("patch", "code"))
            with warnings.catch_warnings():  # torch.jit is deprecated, and still the tool here
                warnings.simplefilter("ignore")
                self._actor = torch.jit.trace(nets.actor, (patch,))  # the same kernels exactly

    def position(self, hm: np.ndarray) -> np.ndarray:
        return self._position.run(None, {"hm": hm[None, None]})[0][0]

    @torch.inference_mode()
    def actor(self, patch: np.ndarray) -> np.ndarray:
        """The angle actor stays in PyTorch (see the class docstring), traced once."""
        t = torch.from_numpy(np.ascontiguousarray(patch))[None, None]
        return self._actor(t)[0].numpy().astype(np.float64)

    def critic_q(self, patch: np.ndarray, code: np.ndarray) -> float:
        c = np.asarray(code, dtype=np.float32)[None]
        return float(self._critic.run(None, {"patch": patch[None, None], "code": c})[0][0])


def make_runtime(name: str, nets: GraspNets, heightmap_size: int):
    """The backend called name (RUNTIMES) for nets; ValueError for any other name."""
    if name == "torch":
        return TorchGraspRuntime(nets)
    if name == "onnx":
        return OnnxGraspRuntime(nets, heightmap_size)
    raise ValueError(f"runtime must be one of {', '.join(RUNTIMES)}, got {name!r}")
