"""ffjax.experiment: the library side of the experiments — episodes as rows, the results store, executors
(inline, local process pool, Ray), figures, and the paper tables / sweeps / ablations as functions.

An ablation in a few lines (the README's example, run as a test)::

    workspace = Workspace()                                   # reuses set-ups and compiled planners
    configs = {"full": PlannerConfig(), "one_level": PlannerConfig().with_max_level(1)}
    rows = {name: [workspace.run_row(config, "cv", "builtin", "straight", seed, point=name) for seed in range(5)]
            for name, config in configs.items()}
    print(summary_table(list(rows), [point_summary(r) for r in rows.values()], label="config"))

The ``ffjax`` console command (``ffjax.experiment._cli:main``) runs ``paper-tables``, ``paper-report``,
``sweep``, ``ablate``, ``soak``, ``maps``, ``demo`` and ``bench NAME``; the scripts in ``experiments/`` call the
same functions.
"""
from ffjax._compiled import memory_maps, release_compiled_kernels

from ._ablate import ABLATION_VARIANTS, qcnet_available, run_ablations, variant_tasks
from ._args import int_at_least, number_above, parse_overrides
from ._benchmark import (
    BENCHMARK_FIELDS,
    BenchmarkStore,
    benchmark_row,
    failures_table,
    family_table,
    scenario_family,
)
from ._commands import benchmarks, run_bench, run_demo
from ._executors import EXECUTORS, EpisodeRunner, RunReport, Task, make_executor, make_task, run_task
from ._figures import (
    episode_gif,
    horizon_figure,
    predictor_comparison_figure,
    profile_figure,
    scene_figure,
    sweep_figures,
)
from ._maps import show_maps
from ._oracle import (
    AGGRESSIVE_BOUNDS,
    COMFORT_BOUNDS,
    OVERTAKE_GRID,
    OracleBounds,
    OracleGrid,
    OracleProfile,
    OracleResult,
    aggressive_grid,
    blocked_mask,
    box_gap,
    default_grid,
    dilate_in_time,
    oracle_row,
    solve_oracle,
)
from ._outputs import export_results, open_results, write_csv, write_json
from ._provenance import Provenance, canonical_config, code_version, config_hash, provenance
from ._report import PAPER_OPM, comparison_tables, load_rows, run_paper_report, select_variants
from ._results import (
    OUTCOMES,
    RESULT_FIELDS,
    RESULT_KEY_FIELDS,
    UNKNOWN,
    DuplicateRowError,
    ImportReport,
    ResultsStore,
    RowError,
    RowProblem,
    validate_row,
)
from ._rows import (
    PLANNERS,
    PREDICTORS,
    PSEUDO_PARAMS,
    Workspace,
    apply_overrides,
    baseline_config,
    checkout_root,
    config_keys,
    default_results_dir,
    default_scenarios_dir,
    make_planner,
    make_predictor,
    planner_config,
    resolve_config,
    resolve_map,
    row_criteria,
    row_provenance,
    run_row,
)
from ._scenario_bench import ScenarioRunner, ScenarioTask, run_benchmark, run_scenario_tasks, scenario_files
from ._soak import NonFinitePlanError, SoakRunner, run_soak, soak_tasks
from ._sweep import jax_cache_arg, parse_grid, parse_value, point_summary, run_sweep, summary_table, wilson
from ._tables import PAPER, paper_summary, run_paper_tables
from ._workerenv import thread_settings, use_jax_cache

__all__ = ["AGGRESSIVE_BOUNDS", "COMFORT_BOUNDS", "OVERTAKE_GRID", "default_grid", "OracleBounds", "OracleGrid",
           "OracleProfile", "OracleResult", "aggressive_grid",
           "blocked_mask", "box_gap", "dilate_in_time", "oracle_row", "solve_oracle",
           "BENCHMARK_FIELDS", "BenchmarkStore", "benchmark_row", "failures_table", "family_table",
           "scenario_family", "run_benchmark", "run_scenario_tasks", "scenario_files", "ScenarioRunner",
           "ScenarioTask",
           "DuplicateRowError", "ImportReport", "OUTCOMES", "Provenance", "RESULT_FIELDS", "RESULT_KEY_FIELDS",
           "ResultsStore", "RowError", "RowProblem", "UNKNOWN", "canonical_config", "code_version", "config_hash",
           "provenance", "validate_row",
           "ABLATION_VARIANTS", "EXECUTORS", "PAPER", "PAPER_OPM", "comparison_tables", "load_rows", "run_paper_report",
           "select_variants", "PLANNERS", "PREDICTORS", "PSEUDO_PARAMS",
           "apply_overrides", "config_keys", "export_results", "int_at_least", "number_above", "NonFinitePlanError",
           "open_results",
           "resolve_config", "row_criteria", "row_provenance", "run_soak", "SoakRunner", "soak_tasks",
           "thread_settings", "memory_maps", "release_compiled_kernels",
           "baseline_config", "benchmarks", "checkout_root", "default_results_dir",
           "default_scenarios_dir", "episode_gif", "EpisodeRunner", "horizon_figure", "jax_cache_arg",
           "make_executor", "make_planner", "make_predictor", "make_task", "paper_summary", "parse_grid",
           "parse_overrides", "parse_value", "planner_config", "predictor_comparison_figure", "point_summary",
           "profile_figure", "qcnet_available",
           "resolve_map", "run_ablations", "run_bench", "run_demo", "run_paper_tables", "run_row",
           "run_sweep", "run_task", "RunReport", "scene_figure", "show_maps", "summary_table", "sweep_figures",
           "Task", "use_jax_cache", "variant_tasks", "wilson", "Workspace", "write_csv", "write_json"]
