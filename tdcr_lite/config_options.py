"""Command-line options built from a frozen configuration dataclass: one option per field.

Each option's help is the comment on its field's line in the dataclass (its meaning and unit), with its default.
Each value is checked by the dataclass itself (`__post_init__`), so a bad one gets the dataclass's own message,
named by its option, before any work starts. A nested dataclass field becomes options with a dotted prefix
(`--augmentation.bias-mm`).

Why argparse and not tyro: the other commands are argparse, and their one-line bad-input messages are tested; tyro
would add a dependency and print its own. What tyro gives on top (options from fields, help from comments) takes
the few lines below.
"""
from __future__ import annotations

import argparse
import dataclasses
import inspect
import re
import typing

_FIELD_LINE = re.compile(r"^\s+(\w+)\s*:[^#]*?(?:#\s?(.*))?$")
_CONTINUATION = re.compile(r"^\s+#\s+(.*)$")


def field_comments(cls) -> dict:
    """{field name: the comment on its line, with the comment lines that continue it} of a dataclass; a field
    without a comment, or a class whose source is not available, gives ''."""
    try:
        lines = inspect.getsource(cls).splitlines()
    except (OSError, TypeError):
        return {}
    names, out, current = {f.name for f in dataclasses.fields(cls)}, {}, None
    for line in lines:
        field_line, continued = _FIELD_LINE.match(line), _CONTINUATION.match(line)
        if field_line and field_line.group(1) in names and field_line.group(1) not in out:
            current = field_line.group(1)
            out[current] = (field_line.group(2) or "").strip()
        elif continued and current is not None:
            out[current] += " " + continued.group(1).strip()
        else:
            current = None
    return out


def _flag(path: str, renames: dict) -> str:
    prefix, _, name = path.rpartition(".")
    name = renames.get(path, name)
    return "--" + (prefix + "." if prefix else "") + name.replace("_", "-")


def _check(base, name: str, kind: type):
    """argparse type: the text as base's field `name` (of type kind), checked by building base's class with it."""
    cls = type(base).__name__

    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            value = text  # let the dataclass name what it expected
        try:
            dataclasses.replace(base, **{name: value})
        except (ValueError, TypeError) as exc:
            message = str(exc).removeprefix(f"{cls}.{name}:").removeprefix(f"{cls}.{name} ").strip()
            head, got, _ = message.rpartition(", got ")
            raise argparse.ArgumentTypeError(f"{head}, got {text!r}" if got else message) from None
        if not isinstance(value, kind):
            raise argparse.ArgumentTypeError(f"expected {kind.__name__}, got {text!r}")
        return value
    return parse


def add_options(parser, base, title: str, renames: dict | None = None, prefix: str = "") -> None:
    """Add one option per field of the dataclass instance `base` to parser, in a group of its own, each absent from
    the parsed arguments unless given: --<field> (renames: {dotted field path: option name}); a bool field is
    --<field> / --no-<field>. Read the given ones back with `changes`."""
    renames = renames or {}
    group = parser.add_argument_group(title) if not prefix else parser
    comments, kinds = field_comments(type(base)), typing.get_type_hints(type(base))
    for f in dataclasses.fields(base):
        path, value = prefix + f.name, getattr(base, f.name)
        if dataclasses.is_dataclass(value):
            add_options(group, value, title, renames, prefix=path + ".")
            continue
        text = comments.get(f.name, "")
        shown = (f"{text} (default: {value!r})" if text else f"default: {value!r}").replace("%", "%%")
        common = {"dest": f"field:{path}", "default": argparse.SUPPRESS, "help": shown}
        if isinstance(value, bool):
            group.add_argument(_flag(path, renames), action=argparse.BooleanOptionalAction, **common)
        else:
            kind = kinds.get(f.name, type(value))
            group.add_argument(_flag(path, renames), type=_check(base, f.name, kind), metavar=kind.__name__.upper(),
                               **common)


def changes(args) -> dict:
    """{dotted field path: value} of every option `add_options` added that the command line gave."""
    return {k.removeprefix("field:"): v for k, v in vars(args).items() if k.startswith("field:")}


def flags(args, renames: dict | None = None) -> list:
    """The options behind `changes(args)`, by name (a bool field's as --<field>, whichever way it was given)."""
    return [_flag(path, renames or {}) for path in changes(args)]


def applied(cfg, given: dict):
    """cfg (a frozen dataclass) with the {dotted field path: value} of `changes` in place, nested ones included."""
    top, nested = {}, {}
    for path, value in given.items():
        head, _, rest = path.partition(".")
        if rest:
            nested.setdefault(head, {})[rest] = value
        else:
            top[head] = value
    return dataclasses.replace(cfg, **top, **{k: applied(getattr(cfg, k), v) for k, v in nested.items()})
