"""SRDF files: every `disable_collisions` pair must name links of the model, or the file is
refused by name (Pinocchio alone skips such a pair without a word)."""

from __future__ import annotations

import re
from functools import lru_cache

import pytest

from clikqp.collision.bodies import (
    example_robot_collision_files,
    make_collision_geometry,
    srdf_pairs,
)
from clikqp.errors import ModelInputError
from clikqp.models.pinocchio_arm import PinocchioArm


@lru_cache(maxsize=1)
def panda() -> PinocchioArm:
    return PinocchioArm.from_example_robot("panda")


def test_the_panda_srdf_of_example_robot_data_names_only_links_of_the_model():
    _, srdf, _ = example_robot_collision_files("panda")
    assert srdf is not None
    text = srdf.read_text()
    expected = re.findall(r'<disable_collisions link1="([^"]+)" link2="([^"]+)"', text)
    assert len(expected) == text.count("<disable_collisions") == 35
    assert srdf_pairs(panda().model, srdf) == expected


def _srdf(tmp_path, body: str):
    path = tmp_path / "robot.srdf"
    path.write_text(f'<?xml version="1.0"?>\n<robot name="panda">\n{body}\n</robot>\n')
    return path


def test_a_pair_naming_a_missing_link_is_refused_naming_the_file_pair_and_link(tmp_path):
    path = _srdf(tmp_path, '<disable_collisions link1="panda_link1" link2="panda_link9" '
                           'reason="Never"/>')
    with pytest.raises(ModelInputError) as info:
        make_collision_geometry(panda(), srdf=path)
    message = str(info.value)
    assert message.startswith(f"srdf: {path}: disable_collisions pair (panda_link1, "
                              "panda_link9) names link 'panda_link9'")
    assert "panda_link7" in message  # the model's links are listed


@pytest.mark.parametrize(("body", "fragment"), [
    ('<disable_collisions link1="panda_link1"/>', "element 0 lacks link1 or link2"),
    ("<disable_collisions", "is not an SRDF (XML) file"),
])
def test_a_malformed_srdf_is_refused_by_name(tmp_path, body, fragment):
    path = _srdf(tmp_path, body)
    with pytest.raises(ModelInputError, match=re.escape(fragment)) as info:
        srdf_pairs(panda().model, path)
    assert str(path) in str(info.value)
