"""A scenario's raw input before the schema reads it, and the one-line error it may become.

The YAML file, the named presets, ``--set`` overrides and their deep merge are plain mappings
here; ``multiswipt.config`` validates them (and re-exports these names). Every bad input is a
``ScenarioError`` of one line that names the key path or file.
"""

from __future__ import annotations

import copy
import difflib
import os
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ValidationError


class ScenarioError(ValueError):
    """A scenario that cannot be used; the message is one line naming the key path or file."""


# --------------------------------------------------------------------------- messages


def _shown(value: Any) -> str:
    """A value from the file as a message may show it (never a long or odd string)."""
    from multiswipt.yaml_safe import shown_key

    text = shown_key(value)
    return repr(value) if text == str(value) else "(the given value)"


def did_you_mean(word: str, choices: list[str]) -> str:
    """`` (did you mean X?)`` for the nearest of ``choices`` (difflib), or ``""``."""
    near = difflib.get_close_matches(word, choices, n=1, cutoff=0.6)
    return f" (did you mean {near[0]}?)" if near else ""


def _key_text(part: Any) -> str:
    """A key as the message shows it: as written, or escaped (``'\\n'``) when unprintable."""
    text = str(part)
    return text if text.isprintable() else repr(text)


# --------------------------------------------------------------------------- raw mappings


PRESETS: dict[str, dict[str, Any]] = {
    # The paper's Table II (with the E_min/E_max swap corrected), one UAV over 5 terminals.
    "paper": {},
    # The text's variant of Sec. V-A1: altitude 10 m.
    "paper_text": {"physics": {"altitude_m": 10.0}},
}


def _preset_data(name: str, prefix: str = "") -> dict[str, Any]:
    """A copy of preset ``name``'s keys; ``prefix`` leads the error (the file it came from)."""
    if not isinstance(name, str):
        raise ScenarioError(f"{prefix}preset: must be a preset name, got {type(name).__name__}")
    if name not in PRESETS:
        raise ScenarioError(
            f"{prefix}preset: unknown preset {_shown(name)} (choose from {', '.join(PRESETS)})"
        )
    return copy.deepcopy(PRESETS[name])


def _deep_merge(base: dict[str, Any], top: dict[str, Any]) -> dict[str, Any]:
    """``top`` over ``base``: a section in both merges key by key, any other value of ``top``
    replaces ``base``'s."""
    out = dict(base)
    for key, value in top.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _deep_merge(out[key], value)
        else:
            out[key] = value
    return out


def read_scenario_file(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The raw mapping of a scenario YAML file, with one-line errors for unreadable files."""
    from multiswipt.yaml_safe import YamlInputError, load_text, read_regular_text

    p = Path(path)
    try:
        data = load_text(read_regular_text(p))
    except YamlInputError as err:
        msg = str(err)
        raise ScenarioError(
            f"{p}: {'no such scenario file' if msg == 'no such file' else msg}"
        ) from None
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ScenarioError(
            f"{p}: the top level must be a mapping of sections, got {type(data).__name__}"
        )
    data.setdefault("name", p.stem)
    return data


# --------------------------------------------------------------------------- overrides


def _number(text: str) -> int | float | None:
    """``text`` as a number, or None. Checked before YAML, whose 1.1 rules read ``1e30`` as a
    string."""
    for cast in (int, float):
        try:
            return cast(text)
        except ValueError:
            continue
    return None


def parse_override(text: str) -> tuple[list[str], Any]:
    """``train.steps=20000`` -> (["train", "steps"], 20000); the value is read as YAML."""
    key, sep, raw = text.partition("=")
    if not sep or not key.strip():
        raise ScenarioError(f"--set {text!r}: expected KEY.PATH=VALUE")
    from multiswipt.yaml_safe import MAX_DEPTH, YamlInputError, load_text, shown_key

    parts = key.strip().split(".")
    if len(parts) > MAX_DEPTH or not all(p.strip() for p in parts):
        raise ScenarioError(
            f"--set {shown_key(key.strip())}: KEY.PATH needs 1 to {MAX_DEPTH} "
            "non-empty names joined by dots"
        )
    value = _number(raw.strip())
    if value is None:
        try:
            value = load_text(raw) if raw.strip() else None
        except YamlInputError as err:
            why = (
                f"value {raw[:40]!r} is not valid YAML"
                if str(err).startswith("not valid YAML")
                else f"the value is refused ({err})"
            )
            raise ScenarioError(f"--set {shown_key(key.strip())}: {why}") from None
    return [p.strip() for p in parts], value


def apply_overrides(data: dict[str, Any], overrides: list[str]) -> dict[str, Any]:
    """Apply ``--set`` overrides to a raw scenario mapping (validation happens afterwards)."""
    data = copy.deepcopy(data)
    for text in overrides:
        path, value = parse_override(text)
        node = data
        for part in path[:-1]:
            child = node.get(part)
            if child is None:
                child = node[part] = {}
            if not isinstance(child, dict):
                raise ScenarioError(f"--set {'.'.join(path)}: {part} is not a section")
            node = child
        node[path[-1]] = value
    return data


def keys_of(model: type[BaseModel], path: list[str]) -> list[str]:
    """The valid keys of ``model``'s section at ``path`` (``[]``: the top level, ``preset``
    included)."""
    for part in path:
        field = model.model_fields.get(part)
        ann = None if field is None else field.annotation
        if not (isinstance(ann, type) and issubclass(ann, BaseModel)):
            return []
        model = ann
    return [*model.model_fields, *(["preset"] if not path else [])]


def format_validation_error(err: ValidationError, source: str, model: type[BaseModel]) -> str:
    """pydantic's first error of validating ``model`` as one line: ``SOURCE: KEY.PATH: what``."""
    first = err.errors()[0]
    loc = [_key_text(p) for p in first["loc"]]
    msg = str(first["msg"])
    if msg.startswith("Value error, "):
        msg = msg[len("Value error, ") :]
    if msg.startswith("@"):
        field, _, msg = msg[1:].partition(": ")
        loc.append(field)
    if first["type"] == "extra_forbidden":
        known = keys_of(model, loc[:-1]) if loc else []
        msg = "unknown key" + did_you_mean(loc[-1], known) if loc else "unknown key"
    elif first["type"] == "missing":
        msg = "required key is missing"
    key = ".".join(loc) if loc else "(top level)"
    more = len(err.errors()) - 1
    tail = f" (and {more} more)" if more else ""
    return " ".join(f"{source}: {key}: {msg}{tail}".splitlines())  # one line, whatever the input
