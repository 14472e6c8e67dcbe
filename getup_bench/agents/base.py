"""The agent protocol: an :class:`Agent` trains on a task and returns a :class:`Policy`.

A policy maps observations ``(N, 27) float32`` to actions ``(N, 5)`` in rad/s, deterministically,
and can be saved, loaded and exported to ONNX (input ``obs``, output ``action``, dynamic batch, rad/s).
Agents are registered by name in :data:`AGENTS`; :func:`get_agent` looks one up.
"""

from __future__ import annotations

import abc
import ast
import collections
import dataclasses
import difflib
import hashlib
import importlib
import io
import json
import math
import os
import re
import sys
import time
import types
import typing
import warnings
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from getup_bench._io import atomic_write_bytes, atomic_write_text
from getup_bench.tasks import semantics as sem
from getup_bench.tasks.banks import POSED, POSTURES, START_SOURCES
from getup_bench.tasks.spec import TaskSpec

VMAX = 2 * math.pi  # rad/s: the action bound (uhg-spec §3)
OBS_DIM, ACT_DIM = sem.OBS_DIM, sem.ACT_DIM


class AgentError(ValueError):
    """Unknown agent or preset, or options an agent cannot use."""


# Preset fields that count things: a --set value below 1 is refused before training starts.
_COUNTS = frozenset({
    "steps", "num_envs", "batch_size", "buffer_size", "train_freq", "policy_delay", "checkpoint_every",
    "num_steps_per_env", "num_learning_epochs", "num_mini_batches", "save_interval",
})  # fmt: skip


def _literal(text: str) -> Any:
    try:
        return ast.literal_eval(text)
    except (ValueError, SyntaxError):
        return text  # a bare word: a string


def _as_type(value: Any, hint: Any) -> tuple[bool, Any]:
    """(ok, value converted to ``hint``): bool/int/float/str, ``X | Y`` unions, ``tuple[X, ...]``."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if hint is Any:
        return True, value
    if hint is type(None):
        return value is None, value
    if origin in (typing.Union, types.UnionType):
        for arg in sorted(args, key=lambda a: a is str):  # "0.1" is a float before it is a string
            ok, converted = _as_type(value, arg)
            if ok:
                return True, converted
        return False, value
    if origin is tuple:
        items = tuple(value) if isinstance(value, list | tuple) else (value,)
        item_types = [args[0]] * len(items) if len(args) == 2 and args[1] is Ellipsis else list(args)
        if len(item_types) != len(items):
            return False, value
        converted = [_as_type(v, t) for v, t in zip(items, item_types, strict=True)]
        return all(ok for ok, _ in converted), tuple(v for _, v in converted)
    if hint is bool:
        return isinstance(value, bool), value
    if hint is int:
        return isinstance(value, int) and not isinstance(value, bool), value
    if hint is float:
        ok = isinstance(value, int | float) and not isinstance(value, bool)
        return ok, float(value) if ok else value
    if hint is str:
        return isinstance(value, str), value
    return isinstance(value, hint), value


def _type_name(hint: Any) -> str:
    if typing.get_origin(hint) is None and hasattr(hint, "__name__"):
        return hint.__name__
    return str(hint).replace("typing.", "")


def _typed_field(preset: Any, key: str, text: str) -> Any:
    """``text`` as a Python literal of the preset field's annotated type."""
    hint = typing.get_type_hints(type(preset))[key]
    ok, value = _as_type(_literal(text), hint)
    current = getattr(preset, key)
    if not ok:
        raise AgentError(f"--set {key}={text}: expected {_type_name(hint)} (now {current!r})")
    if key in _COUNTS and isinstance(value, int) and value < 1:
        raise AgentError(f"--set {key}={text}: must be at least 1 (now {current!r})")
    return value


def check_device(device: str) -> None:
    """Refuse a device string torch cannot use here, naming the fix."""
    if not re.fullmatch(r"cpu|cuda(:\d+)?", device):
        raise AgentError(f"--device {device!r}: use cpu, cuda or cuda:N")
    if device != "cpu":
        import torch

        if not torch.cuda.is_available():
            raise AgentError(
                f"--device {device}: torch {torch.__version__} sees no CUDA GPU here; use --device cpu "
                "(or run on a GPU machine with a CUDA build of torch)"
            )
        index = int(device.partition(":")[2] or 0)
        if index >= torch.cuda.device_count():
            raise AgentError(
                f"--device {device}: this machine has {torch.cuda.device_count()} CUDA device(s)"
            )


class Policy(abc.ABC):
    """A deterministic controller: ``policy(obs[N, 27] float32) -> actions[N, 5]`` rad/s."""

    #: file name suffix of :meth:`save` (``policy<suffix>``)
    suffix: ClassVar[str] = ".pt"
    #: environment steps (transitions) the policy was trained for, where known
    env_steps: int | None = None
    #: how the policy was chosen among the training's checks, where it was (train.json records it)
    selection: dict[str, Any] | None = None

    @abc.abstractmethod
    def __call__(self, obs: np.ndarray) -> np.ndarray: ...

    @abc.abstractmethod
    def save(self, path: str | os.PathLike) -> Path:
        """Write the policy atomically; returns the path."""

    @classmethod
    @abc.abstractmethod
    def load(cls, path: str | os.PathLike) -> Policy: ...

    def export_onnx(self, path: str | os.PathLike) -> Path:
        """ONNX model: input ``obs`` [N, 27] float32 -> output ``action`` [N, 5] float32 rad/s."""
        raise AgentError(f"{type(self).__name__} cannot be exported to ONNX")


class Agent(abc.ABC):
    """A training algorithm with named presets (dataclasses of hyperparameters)."""

    name: ClassVar[str]
    presets: ClassVar[dict[str, Any]]
    default_preset: ClassVar[str]
    policy_class: ClassVar[type[Policy]]
    trainable: ClassVar[bool] = True
    backends: ClassVar[tuple[str, ...]] = ("mujoco",)

    #: ``--set KEY=VALUE`` changes applied to every preset this agent returns (see set_overrides)
    overrides: dict[str, Any] = {}  # noqa: RUF012 - replaced, never mutated, by set_overrides

    def preset(self, name: str | None) -> Any:
        name = name or self.default_preset
        if name not in self.presets:
            close = difflib.get_close_matches(name, self.presets, n=3, cutoff=0.5)
            hint = f" Did you mean: {', '.join(close)}?" if close else ""
            raise AgentError(
                f"unknown preset {name!r} for agent {self.name!r}.{hint} Presets: {', '.join(self.presets)}"
            )
        p = self.presets[name]
        return (
            dataclasses.replace(p, **self.overrides) if self.overrides and dataclasses.is_dataclass(p) else p
        )

    def set_overrides(self, pairs: Sequence[str], preset: str | None = None) -> dict[str, Any]:
        """Apply ``KEY=VALUE`` hyperparameter changes (values parsed as Python literals, checked
        against the field's type annotation) to every preset; returns the parsed changes."""
        base = self.presets[preset or self.default_preset]
        if pairs and not dataclasses.is_dataclass(base):
            raise AgentError(f"agent {self.name!r} has no hyperparameters to --set")
        fields = {f.name: getattr(base, f.name) for f in dataclasses.fields(base)} if pairs else {}
        parsed: dict[str, Any] = {}
        for pair in pairs:
            key, sep, text = pair.partition("=")
            key = key.strip().replace("-", "_")
            if not sep or not key:
                raise AgentError(f"--set {pair!r}: write KEY=VALUE, e.g. --set gamma=0.995")
            if key not in fields:
                close = difflib.get_close_matches(key, fields, n=3, cutoff=0.5)
                hint = f" Did you mean: {', '.join(close)}?" if close else ""
                raise AgentError(
                    f"--set {key}: {self.name} has no hyperparameter {key!r}.{hint} "
                    f"Known: {', '.join(sorted(fields))}"
                )
            parsed[key] = _typed_field(base, key, text.strip())
        self.overrides = parsed
        return parsed

    def preset_label(self, name: str | None) -> str:
        """The preset's name, tagged with a short hash of the overrides when there are any."""
        name = name or self.default_preset
        if not self.overrides:
            return name
        text = ",".join(f"{k}={self.overrides[k]!r}" for k in sorted(self.overrides))
        return f"{name}+{hashlib.sha256(text.encode()).hexdigest()[:8]}"

    def hyperparameters(self, preset: str | None, num_envs: int | None = None) -> dict[str, Any]:
        """The preset as a plain dict (what a result records), with ``num_envs`` overridden."""
        hp = dataclasses.asdict(self.preset(preset))
        if num_envs is not None and "num_envs" in hp:
            hp["num_envs"] = int(num_envs)
        if "time_limit_s" in hp:
            hp["time_limit_s"] = time_limit(self.preset(preset))  # with the env override, as trained
        return hp

    def hyperparameter_defaults(self, preset: str | None) -> dict[str, Any]:
        """The preset class's field defaults: what a field added after a run was recorded meant
        before it existed (as JSON, the form run.json stores)."""
        fields = dataclasses.fields(self.preset(preset))
        return json.loads(json.dumps({f.name: f.default for f in fields if f.default is not dataclasses.MISSING}))

    def default_steps(self, preset: str | None) -> int:
        return int(getattr(self.preset(preset), "steps", 0))

    def resolve_backend(self, preset: str | None, backend: str | None) -> str:
        """``backend``, else the preset's (``"mujoco"`` unless the preset names one)."""
        backend = backend or getattr(self.preset(preset), "backend", "mujoco")
        self.check_backend(backend)
        return backend

    def resolve_device(self, preset: str | None, backend: str, device: str | None) -> str:
        """``device``, else the preset's where it runs on the preset's backend, else ``"cpu"``;
        checked to exist here, so that a run is refused before anything is written."""
        p = self.preset(preset)
        if not device:
            device = getattr(p, "device", "cpu") if backend == getattr(p, "backend", "mujoco") else "cpu"
        check_device(device)
        check_backend_device(backend, device)
        return device

    def backend_and_device(self, preset: Any, backend: str | None, device: str | None) -> tuple[str, str]:
        """The backend and torch device a training run uses: the arguments, else the preset's
        (its device only on its own backend); the CPU backend steps on the CPU only."""
        backend = backend or getattr(preset, "backend", "mujoco")
        self.check_backend(backend)
        device = device or (getattr(preset, "device", "cpu") if backend == getattr(preset, "backend", "mujoco") else "cpu")
        check_backend_device(backend, device)
        return backend, device

    def check_backend(self, backend: str) -> None:
        if backend not in self.backends:
            raise AgentError(
                f"agent {self.name!r} runs on backend(s) {', '.join(self.backends)}, not {backend!r}"
            )

    @abc.abstractmethod
    def train(
        self,
        spec: TaskSpec,
        steps: int,
        seed: int,
        out_dir: str | os.PathLike,
        *,
        backend: str = "mujoco",
        device: str | None = None,
        num_envs: int | None = None,
        preset: str | None = None,
        progress: bool = True,
        resume: bool = True,
        train_bank_size: int | None = None,
    ) -> Policy:
        """Train one seed for ``steps`` environment steps (transitions); checkpoints go to ``out_dir``."""


def check_backend_device(backend: str, device: str) -> None:
    if backend == "mujoco" and device != "cpu":
        raise AgentError("the mujoco backend steps on the CPU; use --backend warp for --device cuda")


def time_limit(preset: Any) -> float | None:
    """The wall-time budget: ``GETUP_BENCH_TIME_LIMIT_S`` (e.g. to fit a GPU lease), else the preset's."""
    return float(os.environ.get("GETUP_BENCH_TIME_LIMIT_S", 0)) or getattr(preset, "time_limit_s", None)


@dataclasses.dataclass(frozen=True)
class LiftSchedule:
    """The trunk lift in training (:attr:`getup_bench.tasks.core.GetUpCore.lift_share`): ``share``
    of the robot's weight at the start, falling linearly to 0 at ``end`` transitions (0: none).

    With ``on_success`` > 0 the lift follows training success instead (HoST's curriculum): it is
    held at its level, and the level drops by a tenth of ``share`` each time at least that fraction
    of the last :attr:`SUCCESS_WINDOW` training episodes ended standing; at ``end`` it is off in
    any case. With ``by_posture`` each start posture (:data:`~getup_bench.tasks.banks.POSTURES`)
    has a level of its own, lowered by its own episodes' outcomes over a window of
    :attr:`POSTURE_WINDOW`, so a way up found from one posture does not take the lift away from
    the others. ``by_source`` does the same per start source
    (:data:`~getup_bench.tasks.banks.START_SOURCES`: the task's own starts, crouches, seats), so
    the seats keep their lift until episodes from seats stand. ``by_robot`` gives each training
    robot (``robots``, the task's order) a level lowered by its own episodes over
    :attr:`SUCCESS_WINDOW`, so on k robots each keeps its lift for as many of its own episodes
    as a one-robot run does (one window pooled over k robots ends the lift k times sooner in
    each robot's experience); on one robot it is the unsplit lift. With ``own_starts`` the agent
    leaves out episodes that began from posed training starts (crouches, seats), so their easier
    successes do not lower the one level. The levels and the outcomes so far are
    :meth:`new_state`'s dict, which :meth:`record` updates and an agent keeps with its checkpoint.
    """

    share: float = 0.0
    end: int = 0
    on_success: float = 0.0
    by_posture: bool = False
    own_starts: bool = False
    by_source: bool = False
    by_robot: bool = False
    robots: tuple[str, ...] = ()

    SUCCESS_WINDOW: ClassVar[int] = 40
    # smaller: each posture sees about a third to a half of the episodes, and all its levels
    # should be passable within the ~1,000 episodes of a 300k-step run
    POSTURE_WINDOW: ClassVar[int] = 20
    LEVELS: ClassVar[int] = 10

    def __post_init__(self) -> None:
        if self.share < 0 or (self.share > 0 and self.end <= 0):
            raise AgentError(
                f"lift_share={self.share}, lift_end={self.end}: the lift needs a share >= 0 and, "
                "when on, lift_end > 0 (the transitions at which it reaches 0), e.g. --set lift_end=150000"
            )
        if not 0 <= self.on_success <= 1:
            raise AgentError(
                f"lift_success={self.on_success}: the training success that lowers the lift is a "
                "fraction in [0, 1] (0: the linear schedule), e.g. --set lift_success=0.5"
            )
        options = (("lift_by_posture", self.by_posture), ("lift_own_starts", self.own_starts),
                   ("lift_by_source", self.by_source), ("lift_by_robot", self.by_robot))  # fmt: skip
        for name, on in options:
            if on and not (self.share and self.on_success):
                raise AgentError(
                    f"{name}=True shapes a success-driven lift: it needs lift_share, lift_end and "
                    "lift_success too, e.g. --set lift_share=0.6 --set lift_end=200000 --set lift_success=0.5"
                )
        splits = [name for name, on in options if on and name != "lift_own_starts"]
        if len(splits) > 1:
            raise AgentError(
                f"{'=True and '.join(splits)}=True: the lift is split one way, by start posture, "
                "start source or training robot; keep one"
            )
        if self.by_source and self.own_starts:
            raise AgentError(
                "lift_by_source=True and lift_own_starts=True: a lift by source gives the own starts "
                "a level of their own already; drop lift_own_starts"
            )

    # what each split's groups are, as error messages name them
    _SPLIT_WHAT: ClassVar[dict[str, str]] = {"posture": "start posture", "source": "start source", "robot": "training robot"}

    @property
    def _split(self) -> str | None:
        """How the lift is split (``posture``, ``source``, ``robot``), None: one level."""
        return "posture" if self.by_posture else "source" if self.by_source else "robot" if self.by_robot else None

    @property
    def groups(self) -> tuple[str, ...] | None:
        """The episode groups that have a level of their own (None: one level for all)."""
        if self._split == "robot" and not self.robots:
            raise AgentError("a lift by training robot needs the task's training robots (LiftSchedule.robots)")
        return {"posture": POSTURES, "source": START_SOURCES, "robot": self.robots, None: None}[self._split]

    @property
    def _key(self) -> str:
        return f"{self._split}s"

    def new_state(self) -> dict[str, Any]:
        if self.groups:
            return {self._key: {g: {"level": self.LEVELS, "outcomes": []} for g in self.groups}}
        return {"level": self.LEVELS, "outcomes": []}

    def of_group(self, state: dict[str, Any], group: str | None = None) -> dict[str, Any]:
        """The level and the current window's outcomes: of ``group`` when split, else the one."""
        return state[self._key][group] if self.groups else state

    def at(self, transitions: int, state: dict[str, Any] | None = None, group: str | None = None) -> float:
        """The share now; split by posture or source, that of episodes of ``group``."""
        if not self.share or transitions >= self.end:
            return 0.0
        if self.on_success:
            state = state or self.new_state()
            return self.share * self.of_group(state, group)["level"] / self.LEVELS
        return self.share * (1.0 - transitions / self.end)

    def record(
        self,
        state: dict[str, Any],
        successes: Iterable[bool],
        postures: Iterable[str | None] | None = None,
        sources: Iterable[str | None] | None = None,
        robots: Iterable[str | None] | None = None,
    ) -> None:
        """Add finished training episodes' outcomes (and, split by posture, source or robot, their
        start postures, sources or robots) to ``state``; lower a level when enough of its last
        window stood (the window then starts afresh, at the new level)."""
        if not self.on_success:
            return
        if not self.groups:
            self._record(state, successes, self.SUCCESS_WINDOW)
            return
        labels = {"posture": postures, "source": sources, "robot": robots}[self._split]
        successes, labels, what = list(successes), list(labels or []), self._SPLIT_WHAT[self._split]
        if len(labels) != len(successes) or not set(labels) <= set(self.groups):
            raise AgentError(
                f"a lift by {what} needs each ended episode's {what} (one of {self.groups}), "
                f"got {labels!r} for {len(successes)} episode(s)"
            )
        window = self.SUCCESS_WINDOW if self._split == "robot" else self.POSTURE_WINDOW
        for g in self.groups:
            mine = [stood for stood, q in zip(successes, labels, strict=True) if q == g]
            self._record(self.of_group(state, g), mine, window)

    def _record(self, group: dict[str, Any], successes: Iterable[bool], window: int) -> None:
        outcomes = group["outcomes"]
        for stood in successes:
            outcomes = [*outcomes, bool(stood)][-window:]
            if len(outcomes) == window and sum(outcomes) >= self.on_success * window:
                group["level"], outcomes = max(0, group["level"] - 1), []
        group["outcomes"] = outcomes


def check_start_shares(preset: Any, *names: str) -> None:
    """Refuse a preset whose training-start shares (``names`` and the posed kinds' options) are
    outside [0, 1), or whose posed shares (crouch, sit, squat) add up to 1 or more."""
    posed = [kind.option for kind in POSED.values()]
    for name in (*names, *posed):
        share = getattr(preset, name)
        if not 0.0 <= share < 1.0:
            raise AgentError(f"{name}={share}: a share of the training starts is in [0, 1), e.g. --set {name}=0.2")
    if sum(getattr(preset, name) for name in posed) >= 1.0:
        shown = ", ".join(f"{name}={getattr(preset, name)}" for name in posed if getattr(preset, name))
        raise AgentError(f"{shown}: these shares of the training starts must add up to less than 1")


def posed_shares(preset: Any) -> dict[str, float]:
    """The preset's share of each posed kind of training start, by generator."""
    return {kind.generator: getattr(preset, kind.option) for kind in POSED.values()}


def training_starts(
    spec: TaskSpec,
    train_bank_size: int | None,
    standing_share: float = 0.0,
    posed: Mapping[str, float] | None = None,
) -> dict[str, Any]:
    """``make_core`` keywords for the training start states: the task's training banks, with the
    near-standing share (:func:`~getup_bench.tasks.banks.with_standing_share`) and the share of
    each posed kind in ``posed`` (by generator: deep crouches, sitting poses, leaning-back squats;
    :func:`~getup_bench.tasks.banks.training_posed`, the same states for every seed). Evaluation
    and the training-start check never see them."""
    shares = [(share, generator) for generator, share in (posed or {}).items() if share]
    if not (standing_share or shares):
        return {"train_bank_size": train_bank_size}
    from getup_bench.tasks import banks as B
    from getup_bench.tasks.envs import task_banks, task_robots

    robots = task_robots(spec, "train")
    banks = task_banks(spec, robots, "train", train_size=train_bank_size)
    if standing_share:
        banks = [B.with_standing_share(r, b, standing_share) for r, b in zip(robots, banks, strict=True)]
    if shares:
        banks = [
            B.with_start_shares(r, b, [(share, B.training_posed(r, generator)) for share, generator in shares])
            for r, b in zip(robots, banks, strict=True)
        ]
    return {"robots": robots, "banks": banks}


class _KeepOpen(io.BytesIO):
    """A BytesIO that survives ``close()`` (libraries close the file objects they are handed)."""

    def close(self) -> None:
        pass


DIGEST_SUFFIX = ".sha256"


def save_atomically(path: str | os.PathLike, write: Callable[[io.BufferedIOBase], Any]) -> Path:
    """Run ``write(file)`` into memory, then write the bytes to ``path`` atomically, and their
    sha256 beside it (``<name>.sha256``), which :func:`trusted` checks before the file is loaded."""
    buf = _KeepOpen()
    write(buf)
    data = buf.getvalue()
    out = atomic_write_bytes(path, data)
    atomic_write_text(_digest_path(out), hashlib.sha256(data).hexdigest() + "\n")
    return out


def _digest_path(path: Path) -> Path:
    return path.with_name(path.name + DIGEST_SUFFIX)


def trusted(path: str | os.PathLike) -> Path:
    """``path`` if getup-bench wrote it: its bytes match the sha256 recorded when it was saved.

    SB3 zips, replay buffers and torch checkpoints hold pickles, and unpickling runs code; a file
    this package did not write (or one changed since) is refused with :class:`AgentError`."""
    path = Path(path)
    record = _digest_path(path)
    fix = "delete it (and its run's seed folder) to train that seed anew, or use a run folder of your own"
    if not record.is_file():
        raise AgentError(f"{path}: no checksum record ({record.name}); not loaded, as it could run code: {fix}")
    want = record.read_text().strip()
    if hashlib.sha256(path.read_bytes()).hexdigest() != want:
        raise AgentError(f"{path}: its bytes differ from those this run wrote; not loaded, as it could run code: {fix}")
    return path


def export_torch_onnx(module: Any, path: str | os.PathLike) -> Path:
    """Export a torch module ``obs [N, 27] -> action [N, 5]`` to ONNX (dynamic batch), atomically."""
    import tempfile

    import torch

    module = module.cpu().eval()
    with tempfile.TemporaryDirectory() as tmp, warnings.catch_warnings():
        # The TorchScript exporter is deprecated but takes ~1 s where torch.export takes ~15 s and
        # prints; small MLPs trace exactly. Switch to dynamo=True once the legacy path goes away.
        warnings.simplefilter("ignore", DeprecationWarning)
        f = Path(tmp, "policy.onnx")
        torch.onnx.export(
            module,
            (torch.zeros(2, OBS_DIM, dtype=torch.float32),),
            str(f),
            input_names=["obs"],
            output_names=["action"],
            dynamic_axes={"obs": {0: "batch"}, "action": {0: "batch"}},
            opset_version=17,
            dynamo=False,
        )
        data = f.read_bytes()
    from getup_bench.agents.baselines import OnnxPolicy  # baselines imports this module

    OnnxPolicy(data, source=f"exported {type(module).__name__}")  # what `eval --policy` will accept
    return atomic_write_bytes(path, data)


_PROGRESS_LINE = re.compile(r": (\d+)/(\d+) steps \(")


def last_progress(text: str) -> tuple[int, int] | None:
    """(steps done, steps in all) of the last line a :class:`ProgressBar` logged in ``text``."""
    found = _PROGRESS_LINE.findall(text)
    return (int(found[-1][0]), int(found[-1][1])) if found else None


@dataclasses.dataclass(frozen=True)
class CheckLine:
    """A model-selection check as a run's log states it: ``stood`` of ``episodes`` training starts
    at ``steps``, and the best check so far."""

    steps: int
    stood: int
    episodes: int
    best_stood: int
    best_steps: int

    def __str__(self) -> str:
        return (
            f"selection check at {self.steps} steps: {self.stood}/{self.episodes} training starts stood "
            f"(best {self.best_stood} at {self.best_steps})"
        )


_CHECK_LINE = re.compile(
    r"selection check at (\d+) steps: (\d+)/(\d+) training starts stood \(best (\d+) at (\d+)\)"
)


def last_check(text: str) -> CheckLine | None:
    """The last :class:`CheckLine` logged in ``text``."""
    found = _CHECK_LINE.findall(text)
    return CheckLine(*map(int, found[-1])) if found else None


class ProgressBar:
    """Progress over environment steps with steps/s and the success rate of the last 100 episodes:
    a tqdm bar on a terminal, else (a log file) one plain line every ``log_every_s`` seconds
    (:func:`last_progress` reads it back)."""

    def __init__(
        self, total: int, desc: str, enabled: bool = True, initial: int = 0, log_every_s: float = 60.0
    ):
        self.window: collections.deque[bool] = collections.deque(maxlen=100)
        self.episodes = 0
        self.bar = None
        self.desc, self.total, self.done = desc, total, initial
        self.log_every_s = log_every_s if enabled and not sys.stderr.isatty() else None
        self._mark = (time.monotonic(), initial)
        if enabled and self.log_every_s is None:
            from tqdm import tqdm

            self.bar = tqdm(total=total, initial=initial, desc=desc, unit="step", dynamic_ncols=True)

    def update(self, steps: int, successes: np.ndarray | None = None) -> None:
        """Advance by ``steps``; ``successes`` are the outcomes of the episodes that just ended."""
        if successes is not None and len(successes):
            self.window.extend(bool(s) for s in np.asarray(successes).ravel())
            self.episodes += len(successes)
        self.done += steps
        if self.bar is not None:
            self.bar.update(steps)
            if self.window:
                self.bar.set_postfix(
                    success=f"{self.success_rate:.0%}", episodes=self.episodes, refresh=False
                )
        elif self.log_every_s is not None:
            now = time.monotonic()
            if now - self._mark[0] >= self.log_every_s:
                rate = (self.done - self._mark[1]) / (now - self._mark[0])
                success = f", success {self.success_rate:.0%}" if self.window else ""
                print(
                    f"{self.desc}: {self.done}/{self.total} steps ({self.done / max(self.total, 1):.0%}), "
                    f"{rate:.0f} steps/s, {self.episodes} episodes{success}",
                    file=sys.stderr, flush=True,
                )  # fmt: skip
                self._mark = (now, self.done)

    def note(self, text: str) -> None:
        """One line ``<desc>: <text>`` beside the progress (above a tqdm bar; in the log otherwise)."""
        if self.bar is not None:
            self.bar.write(f"{self.desc}: {text}", file=sys.stderr)
        elif self.log_every_s is not None:
            print(f"{self.desc}: {text}", file=sys.stderr, flush=True)

    @property
    def success_rate(self) -> float:
        return float(np.mean(self.window)) if self.window else float("nan")

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


# name -> "module:Class" (imported on first use, so `getup-bench --help` stays fast)
AGENTS: dict[str, str] = {
    "crossq": "getup_bench.agents.sb3:CrossQAgent",
    "sac": "getup_bench.agents.sb3:SACAgent",
    "tqc": "getup_bench.agents.sb3:TQCAgent",
    "ppo": "getup_bench.agents.rslrl:PPOAgent",
    "fastsac": "getup_bench.agents.fastsac:FastSACAgent",
    "zero": "getup_bench.agents.baselines:ZeroAgent",
    "random": "getup_bench.agents.baselines:RandomAgent",
    "onnx": "getup_bench.agents.baselines:OnnxAgent",
}


def get_agent(name: str) -> Agent:
    """The agent registered as ``name`` (unknown names raise :class:`AgentError` with close matches)."""
    target = AGENTS.get(name)
    if target is None:
        close = difflib.get_close_matches(name, AGENTS, n=3, cutoff=0.5)
        hint = f" Did you mean: {', '.join(close)}?" if close else ""
        raise AgentError(f"unknown agent {name!r}.{hint} Agents: {', '.join(AGENTS)}")
    module, cls = target.split(":")
    return getattr(importlib.import_module(module), cls)()
