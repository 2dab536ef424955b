"""carbot.shipped: a bare name is a shipped file, anything with a '/' or ending in .yaml a path; errors
list the names."""

from __future__ import annotations

import pytest

from carbot.config import ConfigError
from carbot.shipped import CONFIGS, config_path, formation_path, is_path, names, scenario_path, scene_path, shipped_path


def test_the_shipped_names():
    assert {"square4", "t5", "wedge7"} <= set(names("formations"))
    assert {"lab6x5", "lab6x5_square", "room10x8"} <= set(names("scenes"))
    assert names("sim") == ["t5", "wedge"]
    for name in CONFIGS:
        assert config_path(name).is_file()


@pytest.mark.parametrize("text, path", [("square4", False), ("my_square", False), ("./square4", True),
                                        ("square4.yaml", True), ("x.yml", True), ("/etc/f", True)])
def test_what_is_a_path(text, path):
    assert is_path(text) == path


def test_a_name_is_shipped_even_beside_a_file_of_that_name(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "square4").write_text("[[0, 0], [9, 9]]\n")
    assert formation_path("square4").parent.name == "formations"
    assert scene_path("lab6x5").name == "lab6x5.yaml" and scenario_path("wedge").name == "wedge.yaml"


def test_a_path_is_a_file(tmp_path, monkeypatch):
    mine = tmp_path / "mine.yaml"
    mine.write_text("[[0, 0], [2, 0]]\n")
    assert formation_path(str(mine)) == mine
    monkeypatch.chdir(tmp_path)
    assert formation_path("mine.yaml").name == "mine.yaml"
    (tmp_path / "sub").mkdir()
    assert shipped_path("formations", "mine.yaml", base=tmp_path / "sub") == formation_path("mine.yaml")
    (tmp_path / "sub" / "mine.yaml").write_text("[[0, 0], [3, 0]]\n")
    assert shipped_path("formations", "mine.yaml", base=tmp_path / "sub") == tmp_path / "sub" / "mine.yaml"


@pytest.mark.parametrize("name, problem", [("pentagram", "not a shipped formation"),
                                           ("nowhere/pentagram.yaml", "no such formation file")])
def test_errors_name_the_key_and_list_the_known_names(name, problem):
    with pytest.raises(ConfigError) as caught:
        formation_path(name, "car.yaml", "formation.file")
    assert caught.value.source == "car.yaml" and caught.value.key == "formation.file"
    assert f"{name!r}: {problem} (known names: {', '.join(names('formations'))};" in str(caught.value)


def test_the_foxglove_layout_draws_the_topics_the_swarm_is_published_on():
    import json

    from carbot.shipped import foxglove_layout_path
    from carbot.telemetry.foxglove_scene import FRAME, TOPICS

    layout = json.loads(foxglove_layout_path().read_text())
    panels = layout["configById"]
    three_d = next(config for panel, config in panels.items() if panel.startswith("3D!"))
    assert three_d["followTf"] == FRAME
    shown = {topic for topic, settings in three_d["topics"].items() if settings["visible"]}
    assert shown | {"/tf", "/log"} == set(TOPICS)  # transforms need no toggle; the log has its panel
    assert next(config for panel, config in panels.items() if panel.startswith("RosOut!"))["topicToRender"] == "/log"
    mosaic = json.dumps(layout["layout"])
    assert all(panel in mosaic for panel in panels)
