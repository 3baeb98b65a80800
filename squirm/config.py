"""Run configurations in TOML: ``squirm run [SCENE] --config FILE.toml`` (docs/usage.md).

A file holds ``scene = "NAME"`` and any options of that scene, named as on the
command line without the dashes (``t-end = 8.0`` or ``t_end = 8.0``, ``out =
"outputs/x.h5"``, ``passive = true``).  An option given on the command line
wins over the file; an unknown key is an error naming the closest valid one;
every value goes through the same conversion and range checks as the command line.
"""

from __future__ import annotations

import difflib
import tomllib
from pathlib import Path

from .errors import InputError, input_file

SCENES = ("single", "pair", "wall", "suspension", "rheometer")


def read_toml(path: Path, option: str) -> dict:
    """The TOML table in ``path``; a missing or malformed file is an ``InputError`` of ``option``."""
    path = Path(path)
    input_file(path, option)
    try:
        return tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise InputError(option, f"{path}: not valid TOML ({e})") from None


def load(path: Path) -> dict:
    """The table of a --config file; one-line errors for a missing or malformed file."""
    data = read_toml(path, "--config")
    nested = [k for k, v in data.items() if isinstance(v, dict)]
    if nested:
        raise InputError("--config", f"{path}: tables are not options ([{nested[0]}]); write key = value lines")
    scene = data.get("scene")
    if scene is not None and scene not in SCENES:
        hint = difflib.get_close_matches(str(scene), SCENES, 1)
        raise InputError("--config", f"{path}: scene = {scene!r} is not one of {', '.join(SCENES)}"
                         + (f" (did you mean {hint[0]!r}?)" if hint else ""))
    return data


def scene_of(path: Path) -> str:
    """The scene a configuration file names (for ``squirm run --config FILE``)."""
    scene = load(path).get("scene")
    if scene is None:
        raise InputError("--config", f"{path}: name the scene (scene = \"suspension\", ...) or give it: "
                         "squirm run SCENE --config FILE")
    return scene


def apply(ctx, scene: str, path: Path, kw: dict) -> set:
    """Fill ``kw`` (the command's parameters) from the file where the command line was silent;
    returns the names of the parameters the file sets."""
    from typer._click.core import ParameterSource
    from typer._click.exceptions import BadParameter

    data = load(path)
    named = data.pop("scene", scene)
    if named != scene:
        raise InputError("--config", f"{path} is for scene {named!r}, not {scene!r}")
    params = {}
    for p in ctx.command.params:
        for opt in getattr(p, "opts", []):
            if opt.startswith("--"):
                params[opt[2:]] = p
    params.pop("config", None)
    params.pop("help", None)
    for key in data:  # every key first, then every value
        if (params.get(key) or params.get(key.replace("_", "-"))) is None:
            hint = difflib.get_close_matches(key.replace("_", "-"), list(params), 1)
            raise InputError("--config", f"{path}: unknown key {key!r}"
                             + (f" (did you mean {hint[0]!r}?)" if hint else f"; valid: {', '.join(sorted(params))}"))
    given = set()
    for key, value in data.items():
        p = params.get(key) or params.get(key.replace("_", "-"))
        if ctx.get_parameter_source(p.name) == ParameterSource.COMMANDLINE:
            continue
        flag = bool(getattr(p, "is_flag", False))
        if isinstance(value, bool) != flag or isinstance(value, (list, dict)):
            want = "true or false" if flag else "a single value"
            raise InputError("--config", f"{path}: {key} = {value!r}: expected {want}")
        given.add(p.name)
        try:
            kw[p.name] = p.process_value(ctx, value)
        except BadParameter as e:
            raise InputError("--config", f"{path}: {key} = {value!r}: {e.message}") from None
    return given
