"""SRDF files given to a URDF arm's `[collision]` table: a pair naming a link the arm does
not have, or a file that is not XML, is refused naming the SRDF file (through `clikqp run`
in process and the library, both the same error)."""

from __future__ import annotations

from functools import partial
from pathlib import Path

from clikqp.errors import ScenarioError
from tests.bad_inputs._common import TASKS, run_file
from tests.bad_inputs.cases import Case, register

AREA = "collision: SRDF files"
PANDA = (TASKS / "panda_obstacle.toml").read_text()
assert "[collision]\n" in PANDA


def _run(srdf: str, workdir: Path) -> str:
    (workdir / "robot.srdf").write_text(srdf)
    text = PANDA.replace("[collision]\n", '[collision]\nsrdf = "robot.srdf"\n', 1)
    return run_file(workdir, text)


def srdf_case(label: str, srdf: str, fragment: str) -> Case:
    return Case(f"srdf: {label}", AREA, partial(_run, srdf), ScenarioError, fragment)


register(
    srdf_case("a pair naming a link the Panda does not have",
              '<robot name="panda"><disable_collisions link1="panda_link1" '
              'link2="panda_link9" reason="Never"/></robot>',
              "field 'collision': srdf: robot.srdf: disable_collisions pair (panda_link1, "
              "panda_link9) names link 'panda_link9'"),
    srdf_case("a pair without link2",
              '<robot name="panda"><disable_collisions link1="panda_link1"/></robot>',
              "element 0 lacks link1 or link2"),
    srdf_case("not XML", "disable_collisions panda_link1 panda_link2\n",
              "robot.srdf is not an SRDF (XML) file"),
)
