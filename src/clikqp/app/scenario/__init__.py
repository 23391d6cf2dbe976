"""Scenario files (TOML): a robot, a start, a trajectory, tasks and the methods to compare.

Read once, checked once, built once per job:

- `reader`: the TOML document and the field reader whose errors name the file and field;
- `robot`: the `[robot]` table, one reader per robot type, building the model;
- `parse`: every other field into the frozen specifications of `spec`;
- `spec`: `Scenario`, `TaskSpec`, `MethodSpec`, `ObjectiveSpec`;
- `build`: a job's tasks and limits from the specifications;
- `collision`: `[[obstacles]]` and `[collision]`.

Angles are radians unless the file says `angles = "deg"`; lengths are metres, times
seconds. docs/scenarios.md lists every field.
"""

from clikqp.app.scenario.parse import (
    RESOLUTIONS,
    load_scenario,
    method_fields,
    parse_scenario,
)
from clikqp.app.scenario.reader import (
    MAX_FILE_BYTES,
    MAX_INTEGER,
    MAX_NESTING,
    FieldReader,
)
from clikqp.app.scenario.robot import ROBOT_TYPES
from clikqp.app.scenario.spec import MethodSpec, ObjectiveSpec, Scenario, TaskSpec

__all__ = [
    "MAX_FILE_BYTES",
    "MAX_INTEGER",
    "MAX_NESTING",
    "RESOLUTIONS",
    "ROBOT_TYPES",
    "FieldReader",
    "MethodSpec",
    "ObjectiveSpec",
    "Scenario",
    "TaskSpec",
    "load_scenario",
    "method_fields",
    "parse_scenario",
]
