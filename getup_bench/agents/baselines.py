"""Baselines: ``zero`` (hold the targets), ``random`` (uniform rad/s, seeded) and ``onnx`` (any
exported policy: input ``[N, 27]`` float32, output ``[N, 5]`` actions, times ``action_scale``).

ONNX files are parsed as protobuf and run with onnxruntime; nothing is ever unpickled.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from getup_bench._io import atomic_write_bytes, atomic_write_json
from getup_bench.agents.base import ACT_DIM, OBS_DIM, VMAX, Agent, AgentError, Policy
from getup_bench.tasks.spec import TaskSpec

MAX_ONNX_BYTES = 256 * 1024 * 1024


@dataclass(frozen=True)
class BaselinePreset:
    steps: int = 0


class _JsonPolicy(Policy):
    """A parameter-free policy saved as a small JSON file."""

    suffix = ".json"
    kind: ClassVar[str]
    env_steps = 0

    def _params(self) -> dict[str, Any]:
        return {}

    def save(self, path: str | os.PathLike) -> Path:
        return atomic_write_json(path, {"policy": self.kind, **self._params()})

    @classmethod
    def load(cls, path: str | os.PathLike) -> Policy:
        data = json.loads(Path(path).read_text())
        if data.pop("policy", None) != cls.kind:
            raise AgentError(f"{path} is not a {cls.kind!r} policy file")
        return cls(**data)


class ZeroPolicy(_JsonPolicy):
    """Zero velocity: every target stays where the fall left it."""

    kind = "zero"

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return np.zeros((len(obs), ACT_DIM), dtype=np.float32)

    def export_onnx(self, path: str | os.PathLike) -> Path:
        import onnx
        from onnx import TensorProto, helper

        # action = obs[:, :5] * 0 (keeps the dynamic batch size of the input)
        nodes = [
            helper.make_node(
                "Constant", [], ["starts"], value=helper.make_tensor("s", TensorProto.INT64, [1], [0])
            ),
            helper.make_node(
                "Constant", [], ["ends"], value=helper.make_tensor("e", TensorProto.INT64, [1], [ACT_DIM])
            ),
            helper.make_node(
                "Constant", [], ["axes"], value=helper.make_tensor("a", TensorProto.INT64, [1], [1])
            ),
            helper.make_node(
                "Constant", [], ["zero"], value=helper.make_tensor("z", TensorProto.FLOAT, [], [0.0])
            ),
            helper.make_node("Slice", ["obs", "starts", "ends", "axes"], ["head"]),
            helper.make_node("Mul", ["head", "zero"], ["action"]),
        ]
        graph = helper.make_graph(
            nodes,
            "zero_policy",
            [helper.make_tensor_value_info("obs", TensorProto.FLOAT, ["batch", OBS_DIM])],
            [helper.make_tensor_value_info("action", TensorProto.FLOAT, ["batch", ACT_DIM])],
        )
        model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
        onnx.checker.check_model(model)
        return atomic_write_bytes(path, model.SerializeToString())


class RandomPolicy(_JsonPolicy):
    """Uniform actions in [-2*pi, 2*pi] rad/s from a seeded generator (reproducible per seed)."""

    kind = "random"

    def __init__(self, seed: int = 0):
        self.seed = int(seed)
        self.rng = np.random.default_rng(self.seed)

    def _params(self) -> dict[str, Any]:
        return {"seed": self.seed}

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return self.rng.uniform(-VMAX, VMAX, size=(len(obs), ACT_DIM)).astype(np.float32)


def onnx_dims(value_info) -> list[int | str]:
    """Shape of an ONNX graph input/output: ints, symbolic names, or "?" for unknown dims."""
    return [
        d.dim_value if d.HasField("dim_value") else (d.dim_param or "?")
        for d in value_info.type.tensor_type.shape.dim
    ]


def released_file(name: str | os.PathLike) -> Path:
    """The file ``uhg:FILE`` of the installed official asset set, or a clear error how to install it."""
    from getup_bench.robots import assets

    rel = str(name).removeprefix("uhg:")
    path = assets.uhg_dir() / rel
    if rel not in assets.load_manifest()["files"]:
        raise AgentError(f"{name}: not a file of the official asset set (e.g. uhg:crossq_live.onnx)")
    if not path.is_file():
        raise AgentError(
            f"{name}: not installed; `getup-bench assets fetch uhg` (or --from a checkout of the upstream "
            "repository, whose root holds crossq_live.onnx) installs it"
        )
    return path


class OnnxPolicy(Policy):
    """Runs an ONNX model with onnxruntime; outputs are multiplied by ``action_scale``."""

    suffix = ".onnx"
    _ACTION_NAMES = ("action", "actions", "continuous_actions", "mu", "output")

    def __init__(self, data: bytes, action_scale: float = 1.0, source: str = "policy"):
        import onnx
        import onnxruntime as ort

        if not np.isfinite(action_scale) or action_scale <= 0:
            raise AgentError(f"--action-scale must be a positive number, got {action_scale}")
        self.data, self.action_scale, self.source = data, float(action_scale), source
        try:
            model = onnx.load_from_string(data)
        except Exception as exc:  # protobuf DecodeError and friends
            raise AgentError(f"{source}: not an ONNX model ({type(exc).__name__}: {exc})") from None
        graph = model.graph
        init_names = {i.name for i in graph.initializer}
        inputs = [i for i in graph.input if i.name not in init_names]
        if len(inputs) != 1:
            raise AgentError(
                f"{source}: the model must take one input (obs [N, {OBS_DIM}]), it takes {len(inputs)}"
            )
        dims = onnx_dims(inputs[0])
        float_types = (onnx.TensorProto.FLOAT, onnx.TensorProto.DOUBLE)
        if len(dims) != 2 or dims[1] != OBS_DIM or inputs[0].type.tensor_type.elem_type not in float_types:
            raise AgentError(f"{source}: input {inputs[0].name!r} must be float [N, {OBS_DIM}], got {dims}")
        self.input_name = inputs[0].name
        self.batch = dims[0] if isinstance(dims[0], int) and dims[0] > 0 else None
        self.input_dtype = (
            np.float32 if inputs[0].type.tensor_type.elem_type == onnx.TensorProto.FLOAT else np.float64
        )
        outputs = list(graph.output)
        named = [o for o in outputs if o.name in self._ACTION_NAMES]
        out = named[0] if named else outputs[0] if outputs else None
        if out is None or len(onnx_dims(out)) != 2 or onnx_dims(out)[1] != ACT_DIM:
            got = {o.name: onnx_dims(o) for o in outputs}
            raise AgentError(f"{source}: need an output of shape [N, {ACT_DIM}] (actions); outputs are {got}")
        self.output_name = out.name
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = 1
        self.session = ort.InferenceSession(data, opts, providers=["CPUExecutionProvider"])

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs, dtype=self.input_dtype)
        if self.batch is None:
            chunks = [obs]
        else:  # a fixed batch size: run in chunks, padding the last one
            pad = (-len(obs)) % self.batch
            padded = np.concatenate([obs, np.zeros((pad, obs.shape[1]), obs.dtype)])
            chunks = np.split(padded, len(padded) // self.batch)
        outs = [self.session.run([self.output_name], {self.input_name: c})[0] for c in chunks]
        act = np.concatenate(outs)[: len(obs)].astype(np.float32) * self.action_scale
        if not np.isfinite(act).all():
            raise AgentError(f"{self.source}: the model returned NaN or infinite actions")
        return act

    @classmethod
    def load(cls, path: str | os.PathLike, action_scale: float = 1.0) -> OnnxPolicy:
        """Load an ONNX file; ``uhg:FILE`` names a file of the installed official asset set (the
        released policy is ``uhg:crossq_live.onnx``, tanh outputs: ``action_scale=2*pi``)."""
        path = released_file(path) if str(path).startswith("uhg:") else Path(path)
        if not path.is_file():
            raise AgentError(f"policy file not found: {path}")
        if path.stat().st_size > MAX_ONNX_BYTES:
            raise AgentError(f"{path} is larger than {MAX_ONNX_BYTES // 2**20} MiB")
        return cls(path.read_bytes(), action_scale, source=str(path))

    def save(self, path: str | os.PathLike) -> Path:
        """The model bytes as given (``action_scale`` is not baked in; see :meth:`export_onnx`)."""
        return atomic_write_bytes(path, self.data)

    def export_onnx(self, path: str | os.PathLike) -> Path:
        """A standardized copy: input ``obs``, output ``action`` = model output x action_scale."""
        import onnx
        from onnx import helper, numpy_helper

        model = onnx.load_from_string(self.data)
        g = model.graph
        for node in g.node:
            node.input[:] = ["obs" if n == self.input_name else n for n in node.input]
            node.output[:] = [f"{n}__raw" if n == self.output_name else n for n in node.output]
            node.input[:] = [f"{n}__raw" if n == self.output_name else n for n in node.input]
        next(i for i in g.input if i.name == self.input_name).name = "obs"
        raw = f"{self.output_name}__raw"
        g.initializer.append(numpy_helper.from_array(np.array(self.action_scale, np.float32), "action_scale"))
        g.node.append(helper.make_node("Cast", [raw], ["raw_f32"], to=onnx.TensorProto.FLOAT))
        g.node.append(helper.make_node("Mul", ["raw_f32", "action_scale"], ["action"]))
        del g.output[:]
        g.output.append(helper.make_tensor_value_info("action", onnx.TensorProto.FLOAT, ["batch", ACT_DIM]))
        return atomic_write_bytes(path, model.SerializeToString())


class _BaselineAgent(Agent):
    trainable = False
    default_preset = "default"
    presets: ClassVar[dict[str, Any]] = {"default": BaselinePreset()}
    backends = ("mujoco", "warp")


class ZeroAgent(_BaselineAgent):
    """Zero-velocity baseline (no training)."""

    name = "zero"
    policy_class = ZeroPolicy

    def train(self, spec: TaskSpec, steps: int, seed: int, out_dir, **kw) -> Policy:
        return ZeroPolicy()


class RandomAgent(_BaselineAgent):
    """Uniform random actions, seeded by the run seed (no training)."""

    name = "random"
    policy_class = RandomPolicy

    def train(self, spec: TaskSpec, steps: int, seed: int, out_dir, **kw) -> Policy:
        return RandomPolicy(seed)


class OnnxAgent(_BaselineAgent):
    """An exported policy file; evaluated with ``getup-bench eval --policy FILE.onnx``."""

    name = "onnx"
    policy_class = OnnxPolicy

    def train(self, spec: TaskSpec, steps: int, seed: int, out_dir, **kw) -> Policy:
        raise AgentError("the onnx agent does not train; use `getup-bench eval --policy FILE.onnx --task ID`")
