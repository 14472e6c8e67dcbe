"""Safe loading of submitted ONNX policies: size cap, no external data, standard ops, [N,27] -> [N,5].

ONNX files are protobuf data (no pickles, no code); custom-op domains, functions and external
tensor files are refused so nothing outside the file is ever loaded.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from pathlib import Path

import numpy as np

from getup_bench.agents.base import AgentError
from getup_bench.agents.baselines import OnnxPolicy, onnx_dims

OBS_DIM = 27
ACT_DIM = 5
MAX_ONNX_BYTES = 50 * 1024 * 1024
ALLOWED_DOMAINS = {"", "ai.onnx"}


class PolicyError(ValueError):
    """An ONNX policy that is too large, malformed, or has the wrong interface."""


def read_onnx_bytes(path: str | Path, max_bytes: int = MAX_ONNX_BYTES) -> bytes:
    path = Path(path)
    if not path.is_file():
        raise PolicyError(f"ONNX policy not found: {path}")
    size = path.stat().st_size
    if size > max_bytes:
        raise PolicyError(f"ONNX policy {path} is {size} bytes; the limit is {max_bytes} bytes")
    with path.open("rb") as f:
        data = f.read(max_bytes + 1)
    if len(data) > max_bytes:
        raise PolicyError(f"ONNX policy {path} is larger than the limit of {max_bytes} bytes")
    return data


def check_onnx(data: bytes) -> None:
    """Raise :class:`PolicyError` unless ``data`` is a self-contained float32 ``[N,27] -> [N,5]`` model."""
    import onnx
    from onnx import TensorProto

    try:
        model = onnx.load_from_string(data)
    except Exception as exc:  # protobuf DecodeError and friends
        raise PolicyError(f"not an ONNX model ({type(exc).__name__}: {exc})") from None
    try:
        onnx.checker.check_model(model)
    except onnx.checker.ValidationError as exc:
        raise PolicyError(f"ONNX model fails onnx.checker: {str(exc)[:500]}") from None
    g = model.graph
    if model.functions:
        raise PolicyError("ONNX model defines local functions; only standard operators are accepted")
    bad = sorted({n.domain for n in g.node if n.domain not in ALLOWED_DOMAINS})
    if bad:
        raise PolicyError(
            f"ONNX model uses custom operator domains {bad}; only standard ONNX ops are accepted"
        )
    for t in g.initializer:
        if t.data_location == TensorProto.EXTERNAL:
            raise PolicyError("ONNX model references external tensor data; submit a self-contained file")
    inputs = [i for i in g.input if i.name not in {t.name for t in g.initializer}]
    if len(inputs) != 1:
        raise PolicyError(f"ONNX policy must have exactly one input (observations), has {len(inputs)}")
    if len(g.output) < 1:
        raise PolicyError("ONNX policy has no output")
    for what, vi, dim in (("input", inputs[0], OBS_DIM), ("output", g.output[0], ACT_DIM)):
        if vi.type.tensor_type.elem_type != TensorProto.FLOAT:
            raise PolicyError(f"ONNX policy {what} {vi.name!r} must be float32")
        dims = onnx_dims(vi) if vi.type.tensor_type.HasField("shape") else []
        if len(dims) != 2 or dims[1] != dim or (isinstance(dims[0], int) and dims[0] not in (0, 1)):
            raise PolicyError(f"ONNX policy {what} {vi.name!r} has shape {dims}; expected [N, {dim}]")


def load_policy(data: bytes) -> Callable[[np.ndarray], np.ndarray]:
    """A ``policy_fn(obs[N,27]) -> actions[N,5]`` running the checked model (onnxruntime, CPU)."""
    check_onnx(data)
    try:
        policy = OnnxPolicy(data, source="submitted policy")
        probe = policy(np.zeros((2, OBS_DIM), np.float32))
    except AgentError as exc:
        raise PolicyError(str(exc)) from None
    if probe.shape != (2, ACT_DIM):
        raise PolicyError(
            f"ONNX policy maps a [2, {OBS_DIM}] batch to shape {probe.shape}; expected (2, {ACT_DIM})"
        )
    return policy


PROBE_STEPS = 20


def stored_policy(path: str | Path, sha: str, spec, max_bytes: int = MAX_ONNX_BYTES) -> Callable[[np.ndarray], np.ndarray]:
    """The probed policy of a leaderboard's stored ONNX file, whose bytes must hash to ``sha``
    (the sha256 recorded at submission)."""
    data = read_onnx_bytes(path, max_bytes)
    if sha256(data) != sha:
        raise PolicyError("sha256 differs from the one recorded at submission")
    return probe(data, spec)


def probe(data: bytes, spec) -> Callable[[np.ndarray], np.ndarray]:
    """The policy of ``data`` after the probe ``submit`` and ``verify`` both run: the interface
    checks, then :data:`PROBE_STEPS` steps from evaluation states of every evaluation robot of
    ``spec``, whose actions must be finite and of shape [N, 5]."""
    from getup_bench.tasks.envs import GetUpVectorEnv

    policy = load_policy(data)
    env = GetUpVectorEnv(spec, num_envs=4 * len(spec.eval_robots), split="eval", seed=0, progress=False)
    try:
        obs, _ = env.reset(seed=0)
        for step in range(PROBE_STEPS):
            obs = np.asarray(obs, np.float32)
            try:
                act = np.asarray(policy(obs))
            except Exception as exc:  # onnxruntime raises its own exception types
                raise PolicyError(f"ONNX policy fails on evaluation states: {str(exc)[:300]}") from None
            if act.shape != (obs.shape[0], ACT_DIM):
                raise PolicyError(
                    f"ONNX policy maps a [{obs.shape[0]}, {OBS_DIM}] batch of evaluation states to shape "
                    f"{act.shape}; expected ({obs.shape[0]}, {ACT_DIM})"
                )
            if not np.isfinite(act).all():
                raise PolicyError(f"ONNX policy outputs NaN or infinite actions on evaluation states (step {step})")
            obs, *_ = env.step(act.astype(np.float64))
    finally:
        env.close()
    return policy


def sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()
