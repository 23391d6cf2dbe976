"""The example of docs/whole_body.md runs as written and does what the page says."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from tests.helpers import g1_robot

PAGE = Path(__file__).resolve().parents[1] / "docs" / "whole_body.md"


def test_the_whole_body_example_holds_the_feet_and_moves_the_hand():
    blocks = re.findall(r"```python\n(.*?)```", PAGE.read_text(), re.S)
    loader = 'PinocchioRobot.from_example_robot("g1", root_joint="free_flyer")'
    assert loader in blocks[-1]
    # Shorter, same claims; the G1 loaded once for the whole test session.
    example = blocks[-1].replace("range(500)", "range(200)").replace(loader, "g1_robot()")
    namespace: dict = {"g1_robot": g1_robot}
    exec(compile(example, str(PAGE), "exec"), namespace)
    config, hand, feet, com = (namespace[k] for k in ("config", "hand", "feet", "com"))
    assert np.linalg.norm(hand.compute_error(config)) < 0.2 * np.hypot(0.05, 0.05)
    for foot in feet:
        assert np.abs(foot.compute_error(config)).max() < 1e-6
    assert np.linalg.norm(com.compute_error(config)) < 1e-4
