"""Protocol sweeps: many ``getup-bench run`` runs, resumable, on a local pool or a Ray cluster.

Typical use::

    cfg = protocol_config("paper-loo", agent="crossq", preset="paper")
    run_sweep(cfg, "sweeps/loo", engine="local")   # rerun to resume; finished runs are skipped
"""

from getup_bench.sweep.collect import is_finished, merge_group, merge_groups, read_eval
from getup_bench.sweep.engine import ENGINES, SweepError, SweepOutcome, run_sweep, status_line
from getup_bench.sweep.manifest import Manifest, ManifestError, RunRecord
from getup_bench.sweep.report import write_report
from getup_bench.sweep.runner import CliRunner, RunFailed, Runner, run_one
from getup_bench.sweep.spec import (
    PROTOCOLS,
    Run,
    RunKey,
    SweepConfig,
    SweepConfigError,
    config_from_dict,
    grid,
    load_config,
    parse_seeds,
    protocol_config,
    protocol_tasks,
)

__all__ = [
    "ENGINES",
    "PROTOCOLS",
    "CliRunner",
    "Manifest",
    "ManifestError",
    "Run",
    "RunFailed",
    "RunKey",
    "RunRecord",
    "Runner",
    "SweepConfig",
    "SweepConfigError",
    "SweepError",
    "SweepOutcome",
    "config_from_dict",
    "grid",
    "is_finished",
    "load_config",
    "merge_group",
    "merge_groups",
    "parse_seeds",
    "protocol_config",
    "protocol_tasks",
    "read_eval",
    "run_one",
    "run_sweep",
    "status_line",
    "write_report",
]
