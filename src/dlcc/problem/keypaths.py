"""Key paths (``robot.joints[1].drive.stiffness``) and how values are shown in messages."""

from __future__ import annotations

import copy
import difflib
import json
import math
import re
from collections.abc import Mapping
from typing import Any

from dlcc.problem.keys import _SOLVER_INTEGERS, _TOP_KEYS
from dlcc.problem.schema import ProblemError

_SHOW_LIMIT = 80


def _key_text(key: Any) -> str:
    text = str(key)
    if re.fullmatch(r"[A-Za-z0-9_\-]+", text):
        return text
    return _quote(text)


def _quote(text: str) -> str:
    """Double-quoted, escaped, printable, at most ``_SHOW_LIMIT`` characters."""
    quoted = json.dumps(text[:_SHOW_LIMIT], ensure_ascii=False)
    return "".join(c if c.isprintable() else f"\\u{ord(c):04x}" for c in quoted)


def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


def _name_hint(data: Any) -> str | None:
    if isinstance(data, Mapping):
        meta = data.get("problem")
        name = meta.get("name") if isinstance(meta, Mapping) else None
        if isinstance(name, str) and name.strip():
            return name if name.isprintable() else _quote(name)
    return None


def _show(value: Any) -> str:
    """Format a value TOML-like, short enough for a one-line message."""
    text = _format(value, depth=0)
    if len(text) > _SHOW_LIMIT:
        text = text[: _SHOW_LIMIT - 3] + "..."
    return text


def _format(value: Any, depth: int) -> str:
    if value is None:
        return "nothing"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, int):
        return str(value) if value.bit_length() <= 64 else f"an integer of {value.bit_length()} bits"
    if isinstance(value, str):
        return _quote(value)
    if depth > 2:
        return "..."
    if isinstance(value, (list, tuple)):
        items = [_format(v, depth + 1) for v in list(value)[:8]]
        if len(value) > 8:
            items.append("...")
        return "[" + ", ".join(items) + "]"
    if isinstance(value, Mapping):
        items = [f"{_key_text(k)} = {_format(v, depth + 1)}" for k, v in list(value.items())[:6]]
        if len(value) > 6:
            items.append("...")
        return "{" + ", ".join(items) + "}"
    return _quote(" ".join(str(value).split()))


def _clean(value: Any) -> Any:
    """Deep copy as plain TOML data: dicts without ``None`` values, lists."""
    if isinstance(value, Mapping):
        return {str(k): _clean(v) for k, v in value.items() if v is not None}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    return copy.deepcopy(value)


_TOKEN = re.compile(r"([A-Za-z_][A-Za-z0-9_\-]*)((?:\[\d+\])*)$")


def _parse_path(key_path: Any, label: str) -> list:
    """Split ``"robot.joints[1].drive.stiffness"`` into keys and indices."""
    if not isinstance(key_path, str) or not key_path:
        raise ProblemError(f"{label}: {_show(key_path)}: a key path must be a non-empty string")
    tokens: list = []
    for part in key_path.split("."):
        match = _TOKEN.match(part)
        if match is None:
            raise ProblemError(
                f"{label}: {_quote(key_path)}: malformed key path (expected like robot.joints[1].drive.stiffness)"
            )
        tokens.append(match.group(1))
        tokens.extend(int(index) for index in re.findall(r"\[(\d+)\]", match.group(2)))
    if tokens and tokens[0] == "trajectory" and len(tokens) > 1 and tokens[1] == "from_":
        tokens[1] = "from"
    return tokens


def _set_path(data: dict, key_path: str, value: Any, label: str) -> None:
    tokens = _parse_path(key_path, label)
    if tokens[0] not in _TOP_KEYS:
        hint = difflib.get_close_matches(tokens[0], _TOP_KEYS, n=1, cutoff=0.6)
        extra = f", did you mean '{hint[0]}'?" if hint else ""
        raise ProblemError(f"{label}: {key_path}: unknown key path{extra} (got {_show(value)})")
    if (
        tokens[0] == "solver"
        and len(tokens) == 2
        and tokens[1] in _SOLVER_INTEGERS
        and isinstance(value, float)
        and value.is_integer()
    ):
        value = int(value)
    node: Any = data
    for position, token in enumerate(tokens):
        last = position == len(tokens) - 1
        done = _format_path(tokens[:position])
        if isinstance(token, int):
            if not isinstance(node, list):
                raise ProblemError(f"{label}: {key_path}: {done} is not a list (got {_show(value)})")
            if token >= len(node):
                raise ProblemError(
                    f"{label}: {key_path}: index out of range, {done} has {len(node)} items (got {token})"
                )
            if last:
                node[token] = value
            else:
                node = node[token]
            continue
        if not isinstance(node, dict):
            raise ProblemError(f"{label}: {key_path}: {token} is not inside a table (got {_show(value)})")
        if last:
            if value is None:
                node.pop(token, None)
            else:
                node[token] = value
        else:
            if node.get(token) is None:
                if isinstance(tokens[position + 1], int):
                    raise ProblemError(
                        f"{label}: {key_path}: {token} is not set, so it has no items (got {_show(value)})"
                    )
                node[token] = {}
            node = node[token]


def _format_path(tokens: list) -> str:
    text = ""
    for token in tokens:
        text = text + f"[{token}]" if isinstance(token, int) else _join(text, token)
    return text


def _plain(value: Any) -> Any:
    """Convert NumPy scalars/arrays and tuples to plain Python data."""
    if type(value).__module__ == "numpy" and hasattr(value, "tolist"):
        return value.tolist()
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, Mapping):
        return {k: _plain(v) for k, v in value.items()}
    return value
