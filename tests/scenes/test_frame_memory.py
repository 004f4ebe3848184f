"""A camera too large for the machine is refused before anything is allocated, naming
camera.width and camera.height (scenes/frame_memory.py), by the renderer and by both
references; the memory limits themselves are checked as bad input."""

from __future__ import annotations

import dataclasses

import pytest
from crossrender.cli.commands import main
from crossrender.scenes import BadInput, SceneError

from crossrender import scenes

HUGE = 32768


def _scene(width=HUGE, height=HUGE, render=""):
    text = (scenes.library_dir() / "spheres-kd.toml").read_text()
    text = "\n".join(f"width = {width}" if line.startswith("width =") else
                     f"height = {height}" if line.startswith("height =") else line for line in text.splitlines())
    return scenes.loads(text + "\n" + render, path="huge.toml")


@pytest.mark.parametrize("who", ["zbuffer", "scanline", "abuffer", "embree", "mitsuba"])
def test_a_frame_past_the_limit_is_refused_naming_the_camera(who):
    scene = _scene()
    with pytest.raises(SceneError) as info:
        if who == "embree":
            from crossrender.references import embree
            embree.render(scene)
        elif who == "mitsuba":
            from crossrender.references import mitsuba
            mitsuba.render(scene, mode="center")
        else:
            from crossrender import renderer
            renderer.render(scene, who)
    message = str(info.value)
    assert message.startswith("huge.toml: camera.width: 32768 x 32768 pixels") and "frame_memory" in message


def test_the_limit_is_the_scenes_own_or_the_environments(monkeypatch):
    from crossrender import renderer

    small = _scene(256, 256, "")
    tight = dataclasses.replace(small, render=dataclasses.replace(small.render, frame_memory=1e-4))
    with pytest.raises(SceneError, match="camera.width"):
        renderer.render(tight, "zbuffer")
    monkeypatch.setenv("CROSSRENDER_FRAME_MEMORY", "0.0001")
    with pytest.raises(SceneError, match="CROSSRENDER_FRAME_MEMORY"):
        renderer.render(small, "zbuffer")
    monkeypatch.setenv("CROSSRENDER_FRAME_MEMORY", "lots")
    with pytest.raises(BadInput, match="CROSSRENDER_FRAME_MEMORY: expected a number"):
        renderer.render(small, "zbuffer")
    monkeypatch.delenv("CROSSRENDER_FRAME_MEMORY")
    assert renderer.render(small, "zbuffer").ids.shape == (256, 256)


@pytest.mark.parametrize("key", ["fragment_memory", "frame_memory"])
def test_an_absurd_memory_limit_is_a_scene_error(key):
    with pytest.raises(SceneError, match=f"render.{key}"):
        _scene(64, 64, f"[render]\n{key} = 1e300\n")


def test_the_cli_refuses_a_huge_camera_with_one_line(tmp_path, capsys):
    path = tmp_path / "huge.toml"
    text = (scenes.library_dir() / "spheres-kd.toml").read_text()
    path.write_text("\n".join(f"width = {HUGE}" if line.startswith("width =") else
                              f"height = {HUGE}" if line.startswith("height =") else line
                              for line in text.splitlines()) + "\n")
    for command in (["render", str(path), "-o", str(tmp_path / "o")],
                    ["compare", str(path), "--out", str(tmp_path / "o")]):
        assert main(command) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "camera.width" in err[0], err
    assert not (tmp_path / "o").exists()
