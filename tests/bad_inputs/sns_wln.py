"""SNS and weighted least norm given bad parameters, row limits or hard bounds they lack."""

from __future__ import annotations

import numpy as np

from clikqp.errors import NonFiniteError
from clikqp.limits.collision import CollisionLimit
from clikqp.limits.velocity import VelocityLimit
from clikqp.resolvers.sns import SaturationInNullSpace
from clikqp.resolvers.weighted_least_norm import WeightedLeastNorm
from tests.bad_inputs.cases import register
from tests.bad_inputs.library_api import api, step
from tests.bad_inputs.scenario_files import file_case

AREA = "SNS and weighted least norm"
WLN_ROW = 'name = "WLN"\nresolver = "weighted_least_norm"'
SNS_ROW = 'name = "SNS OM A + bounds"\nresolver = "sns"'
STRETCHED = np.zeros(3)

register(
    api("SaturationInNullSpace(rank_tolerance=0)",
        lambda: SaturationInNullSpace([], rank_tolerance=0.0), fragment="rank_tolerance",
        area=AREA),
    api('SaturationInNullSpace(rank_tolerance="small")',
        lambda: SaturationInNullSpace([], rank_tolerance="small"),  # type: ignore[arg-type]
        fragment="rank_tolerance", area=AREA),
    api("SaturationInNullSpace with a collision limit (rows)",
        lambda: SaturationInNullSpace([], limits=[CollisionLimit.__new__(CollisionLimit)]),
        fragment="collision gives inequality rows", area=AREA),
    api("SNS step at the stretched (singular) arm",
        step(lambda task: SaturationInNullSpace([task], limits=[VelocityLimit(np.ones(3))]),
             q=STRETCHED), NonFiniteError, "singular task Jacobian", area=AREA),
    api("WeightedLeastNorm(damping=-1)", lambda: WeightedLeastNorm([], damping=-1.0),
        fragment="damping", area=AREA),
    api("WeightedLeastNorm with a velocity limit",
        lambda: WeightedLeastNorm([], limits=[VelocityLimit(np.ones(3))]),
        fragment="takes no objectives or limits", area=AREA),
    api("WLN step at the stretched (singular) arm",
        step(lambda task: WeightedLeastNorm([task]), q=STRETCHED), NonFiniteError,
        "set a damping > 0", area=AREA),
    file_case("hard limits on the weighted least norm",
              ((WLN_ROW, WLN_ROW + '\nlimits = ["position"]'),), field="methods["),
    file_case("sns rank_tolerance = 2", ((SNS_ROW, SNS_ROW + "\nrank_tolerance = 2"),),
              field="methods["),
    file_case("weighted least norm with an objective",
              ((WLN_ROW, WLN_ROW + '\nobjective = "om_a"'),), field="methods["),
)
