"""Training curves of a run folder: each seed's model-selection checks (the share of its training
starts the deterministic policy stood up from) against transitions per training robot, one panel
per task family, so runs of different k share one axis and one lift schedule."""

from __future__ import annotations

import json
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

from getup_bench._io import figure_png
from getup_bench.tasks.registry import UnknownTaskError, get_spec

# panel order and titles; procedural tasks have no fixed k and are left out
FAMILIES = {"specialist": "specialists", "scale": "scaling", "loo": "leave-one-out", "all": "shared"}


@dataclass(frozen=True)
class SeedChecks:
    """One seed's selection checks (``steps`` in transitions, ``stood`` as a share of ``episodes``)."""

    task: str
    group: str
    seed: int
    family: str
    k: int  # training robots
    steps: tuple[int, ...]
    stood: tuple[float, ...]
    selected: int | None
    lift_end: int | None

    @property
    def per_robot(self) -> tuple[float, ...]:
        """The checks' transitions divided by the number of training robots."""
        return tuple(s / self.k for s in self.steps)


def _lift_end(group_dir: Path) -> int | None:
    try:
        hp = json.loads((group_dir / "run.json").read_text())["hyperparameters"]
    except (OSError, ValueError, KeyError):
        return None
    return hp.get("lift_end") if hp.get("lift_share") else None


def selection_checks(root: Path, groups: set[tuple[str, str, str]] | None = None) -> list[SeedChecks]:
    """Every ``<task>/<agent>-<preset>/seed-<k>/train.json`` under ``root`` that lists selection
    checks (a run folder of `getup-bench run`, a sweep folder or a copy of its finished seeds); only
    the ``(task, agent, preset)`` groups of ``groups`` (:attr:`RunKey.group`) where given."""
    folders = None if groups is None else {(task, f"{agent}-{preset}") for task, agent, preset in groups}
    out = []
    for path in sorted(root.glob("*/*/seed-*/train.json")):
        seed_dir, group_dir = path.parent, path.parent.parent
        task = group_dir.parent.name
        if folders is not None and (task, group_dir.name) not in folders:
            continue
        try:
            selection = json.loads(path.read_text()).get("selection") or {}
            spec = get_spec(task)
            seed = int(seed_dir.name.removeprefix("seed-"))
        except (OSError, ValueError, UnknownTaskError):
            continue
        checks = selection.get("checks") or []
        if not checks or spec.family not in FAMILIES:
            continue
        out.append(
            SeedChecks(
                task=task,
                group=group_dir.name,
                seed=seed,
                family=spec.family,
                k=len(spec.train_robots),
                steps=tuple(c["steps"] for c in checks),
                stood=tuple(c["stood"] / c["episodes"] for c in checks),
                selected=selection.get("selected_steps"),
                lift_end=_lift_end(group_dir),
            )
        )
    return out


def plot_selection_checks(curves: list[SeedChecks], title: str) -> bytes:
    """PNG: one panel per task family; a thin line per seed, a thick one for each task's (and
    group's) mean over its seeds (each read linearly between its checks), a ring at each seed's
    selected model and a dotted line where the lift ends."""

    import matplotlib.pyplot as plt
    import numpy as np

    by_family: dict[str, dict[tuple[str, str], list[SeedChecks]]] = defaultdict(lambda: defaultdict(list))
    for c in curves:
        by_family[c.family][(c.task, c.group)].append(c)
    families = [f for f in FAMILIES if f in by_family]
    if not families:
        raise ValueError("no seed with selection checks (train.json 'selection') to plot")
    fig, axes = plt.subplots(1, len(families), figsize=(4.2 * len(families) + 1, 4.2), sharey=True, squeeze=False)
    several_groups = len({g for f in by_family.values() for _, g in f}) > 1
    for ax, family in zip(axes[0], families, strict=True):
        lift_ends = set()
        for i, ((task, group), seeds) in enumerate(sorted(by_family[family].items())):
            color = f"C{i % 10}"
            for s in seeds:
                ax.plot(np.array(s.per_robot) / 1e3, 100 * np.array(s.stood), color=color, alpha=0.3, lw=0.8)
                if s.selected in s.steps:
                    j = s.steps.index(s.selected)
                    ax.plot(s.per_robot[j] / 1e3, 100 * s.stood[j], "o", mfc="none", color=color, ms=5, alpha=0.7)
                if s.lift_end:
                    lift_ends.add(s.lift_end / s.k)
            label = task.removeprefix("GetUp-") + (f" ({group})" if several_groups else "")
            # a resumed seed checks at other steps than the rest: each is interpolated between its checks
            grid = np.array(sorted(set().union(*(s.steps for s in seeds))))
            grid = grid[grid <= min(s.steps[-1] for s in seeds)]
            mean = 100 * np.mean([np.interp(grid, s.steps, s.stood) for s in seeds], axis=0)
            ax.plot(grid / seeds[0].k / 1e3, mean, color=color, lw=2, label=f"{label}, {len(seeds)} seed(s)")
        for x in sorted(lift_ends):
            ax.axvline(x / 1e3, color="0.4", ls=":", lw=1)
        ks = sorted({s.k for seeds in by_family[family].values() for s in seeds})
        ax.set_title(f"{FAMILIES[family]} (k = {', '.join(map(str, ks))})", fontsize=10)
        ax.set_xlabel("transitions per training robot (thousands)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=6.5, loc="lower right")
    axes[0][0].set_ylabel("training starts stood up (%)")
    axes[0][0].set_ylim(-2, 102)
    fig.suptitle(title + "  (ring: selected model; dotted: lift off)", fontsize=10)
    fig.tight_layout()
    data = figure_png(fig)
    plt.close(fig)
    return data


def write_selection_checks(root: Path, groups: set[tuple[str, str, str]], png: Path, title: str) -> int:
    """Draw :func:`plot_selection_checks` of ``groups``' seeds under ``root`` into ``png`` (written
    atomically); the number of seeds drawn, 0 (and nothing written) when none has checks."""
    import matplotlib

    matplotlib.use("Agg")
    from getup_bench._io import atomic_write_bytes

    curves = selection_checks(root, groups)
    if curves:
        atomic_write_bytes(png, plot_selection_checks(curves, title))
    return len(curves)
