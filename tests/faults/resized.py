"""A bundled scene written into a folder at another size: the fault tests' inputs."""

from __future__ import annotations

from pathlib import Path

from crossrender import scenes


def resized_scene(folder: Path, name: str, width: int, height: int) -> Path:
    text = (scenes.library_dir() / f"{name}.toml").read_text()
    lines = [f"width = {width}" if line.startswith("width =") else
             f"height = {height}" if line.startswith("height =") else line for line in text.splitlines()]
    path = folder / f"{name}.toml"
    path.write_text("\n".join(lines) + "\n")
    return path
