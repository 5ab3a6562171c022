"""ffjax.experiment: running and recording the experiments (this part: the results store and provenance)."""
from ._provenance import Provenance, canonical_config, code_version, config_hash, provenance
from ._results import (OUTCOMES, RESULT_FIELDS, RESULT_KEY_FIELDS, UNKNOWN, DuplicateRowError, ImportReport,
                       ResultsStore, RowError, RowProblem, validate_row)

__all__ = ["DuplicateRowError", "ImportReport", "OUTCOMES", "Provenance", "RESULT_FIELDS", "RESULT_KEY_FIELDS",
           "ResultsStore", "RowError", "RowProblem", "UNKNOWN", "canonical_config", "code_version", "config_hash",
           "provenance", "validate_row"]
