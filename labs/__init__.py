"""Lab sheets and grading; uses sim, never app.

The public face of the package — what the REST layer, the workers and the
CLI call — is re-exported here; the modules behind it are private.
"""

from . import builtin as _builtin  # noqa: F401  (registers the built-in labs' metrics)
from .builtin import builtin_sheet, builtin_sheets
from .conditions import BenchConditions, bench_conditions
from .errors import GraderError, SheetError, SheetIssue, SubmissionFormatError
from .feedback import hidden_paths, student_view
from .grading import Grade, grade, submission_schema, visible
from .reader import load_sheet, parse_sheet, validate_sheet
from .sheet import AuditThresholds, LabSheet, Task
from .submissions import Recording
from .variants import (
                       GivenVariant,
                       KeyedSource,
                       SheetSeed,
                       VariantSource,
                       draw_specs,
                       draw_variant,
                       task_specs,
                       variant_setup,
)

__all__ = ["AuditThresholds", "BenchConditions", "GivenVariant", "Grade", "GraderError", "KeyedSource", "LabSheet",
           "Recording", "SheetError", "SheetIssue", "SheetSeed", "SubmissionFormatError", "Task", "VariantSource",
           "bench_conditions", "builtin_sheet", "builtin_sheets", "draw_specs", "draw_variant", "grade",
           "hidden_paths", "load_sheet", "parse_sheet", "student_view", "submission_schema", "task_specs",
           "validate_sheet", "variant_setup", "visible"]
