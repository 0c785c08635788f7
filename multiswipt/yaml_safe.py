"""Reading YAML that anyone may have written: bounded in size and depth, regular files only,
duplicate keys and aliases refused, and YAML 1.2 numbers (``1e30``, ``1.0e30``) read as numbers.

Errors are ``YamlInputError``s whose message names the problem and at most a key, never the
file's contents (a scenario path may point at a private file).
"""

from __future__ import annotations

import os
import re
import stat
from pathlib import Path
from typing import Any

import yaml

#: Largest scenario file read (bytes): a real one is a few kB.
MAX_FILE_BYTES = 1 << 20
#: Deepest nesting of mappings and lists (a scenario needs 4: agent.hyperparameters.x[i]).
MAX_DEPTH = 16
#: Longest key shown in a message; longer or odd keys are not echoed.
_KEY_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_.-]{0,63}$")

# YAML 1.1 (PyYAML) reads 1e30 and 1.0e30 as strings: it wants a dot and a signed exponent.
_FLOAT_12 = re.compile(
    r"""^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)(?:[eE][-+]?[0-9]+)?$
                           |^[-+]?\.(?:inf|Inf|INF)$|^\.(?:nan|NaN|NAN)$""",
    re.X,
)


class YamlInputError(ValueError):
    """A YAML text or file that is refused; the message is one line without its contents."""


def shown_key(key: Any) -> str:
    """``key`` as a message may show it: itself when it is a plain name, else a placeholder."""
    text = str(key)
    return text if _KEY_RE.match(text) else "(a key that is not a plain name)"


class BoundedLoader(yaml.SafeLoader):
    """``SafeLoader`` with a depth bound, duplicate-key refusal and YAML 1.2 floats."""

    yaml_implicit_resolvers = {
        k: list(v) for k, v in yaml.SafeLoader.yaml_implicit_resolvers.items()
    }

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self._depth = 0

    def compose_node(self, parent, index):  # PyYAML's signature
        self._depth += 1
        try:
            mark = self.peek_event().start_mark
            if self._depth > MAX_DEPTH:
                raise YamlInputError(
                    f"nested deeper than {MAX_DEPTH} levels at line {mark.line + 1}"
                )
            # An alias re-uses a node, so a few lines can stand for billions of values.
            if self.check_event(yaml.events.AliasEvent):
                raise YamlInputError(f"aliases (*name) are not supported, at line {mark.line + 1}")
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_mapping(self, node, deep=False):  # PyYAML's signature
        seen = set()
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                continue
            key = self.construct_object(key_node, deep=True)
            try:
                hash(key)
            except TypeError:
                raise YamlInputError(
                    f"a mapping key at line {key_node.start_mark.line + 1} is not a plain value"
                ) from None
            if key in seen:
                raise YamlInputError(
                    f"{shown_key(key)}: duplicate key at line {key_node.start_mark.line + 1}"
                )
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


BoundedLoader.add_implicit_resolver("tag:yaml.org,2002:float", _FLOAT_12, list("-+0123456789."))


def load_text(text: str) -> Any:
    """Parse one YAML document with ``BoundedLoader``; syntax errors say the line only."""
    loader = None
    try:
        loader = BoundedLoader(text)  # the reader refuses control characters right here
        return loader.get_single_data()
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        raise YamlInputError(f"not valid YAML{where}") from None
    except RecursionError:  # a guard beyond MAX_DEPTH, should the composer ever recurse elsewhere
        raise YamlInputError(f"nested deeper than {MAX_DEPTH} levels") from None
    finally:
        if loader is not None:
            loader.dispose()


def read_regular_text(path: str | os.PathLike[str], max_bytes: int = MAX_FILE_BYTES) -> str:
    """The UTF-8 text of a regular file of at most ``max_bytes``; FIFOs, devices and folders are
    refused before anything is opened, so none of them can block or stream forever."""
    p = Path(path)
    try:
        st = p.stat()
    except FileNotFoundError:
        raise YamlInputError("no such file") from None
    except OSError as err:
        raise YamlInputError(f"cannot read ({(err.strerror or 'error').lower()})") from None
    if stat.S_ISDIR(st.st_mode):
        raise YamlInputError("is a directory, not a file")
    if not stat.S_ISREG(st.st_mode):
        raise YamlInputError("is not a regular file (a device, pipe or socket)")
    if st.st_size > max_bytes:
        raise YamlInputError(f"is {st.st_size} bytes, larger than the {max_bytes} bytes allowed")
    try:
        # O_NONBLOCK: should the path be swapped for a FIFO after the check, open does not wait.
        fd = os.open(p, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
        with os.fdopen(fd, "rb") as fh:
            data = fh.read(max_bytes + 1)
    except OSError as err:
        raise YamlInputError(f"cannot read ({(err.strerror or 'error').lower()})") from None
    if len(data) > max_bytes:
        raise YamlInputError(f"is larger than the {max_bytes} bytes allowed")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        raise YamlInputError("cannot read (not UTF-8 text)") from None
