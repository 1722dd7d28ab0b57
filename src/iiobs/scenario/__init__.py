"""Scenarios: the TOML file's typed tables (:mod:`.tables`), the checked scenario
(:mod:`.spec`), resolved against the robots (:mod:`.setup`) and run (:mod:`.runs`); estimator
knobs from tuned-settings files (:mod:`.knobs`)."""

from .knobs import load_tuned, tuned_document, tuned_knobs
from .runs import (
    BATCH_LOG_BYTES,
    PreparedRun,
    prepare_run,
    run_prepared,
    run_scenario,
    simulate,
)
from .setup import (
    Setup,
    make_delay,
    mobility_axis,
    model_friction,
    observer_parameters,
    resolve,
    vector_or_default,
)
from .spec import (
    FEEDBACKS,
    SCENARIO_DIR,
    Scenario,
    arm_scenario,
    load_scenario,
    paper_scenario,
    parse_scenario,
    scenario_data,
    set_key,
)
from .tables import ScenarioFile, parse_knobs

__all__ = [
    "BATCH_LOG_BYTES",
    "FEEDBACKS",
    "SCENARIO_DIR",
    "ScenarioFile",
    "PreparedRun",
    "Scenario",
    "Setup",
    "arm_scenario",
    "load_scenario",
    "load_tuned",
    "make_delay",
    "mobility_axis",
    "model_friction",
    "observer_parameters",
    "paper_scenario",
    "parse_knobs",
    "parse_scenario",
    "prepare_run",
    "resolve",
    "run_prepared",
    "run_scenario",
    "scenario_data",
    "set_key",
    "simulate",
    "tuned_document",
    "tuned_knobs",
    "vector_or_default",
]
