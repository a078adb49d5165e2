"""Frozen dataclasses from YAML and back: type-checked, unknown keys refused, ``key=value``
overrides; every error a ``ConfigError`` naming the file and key. Used by the tracking
config (``config``), the training configs and the specs stored beside weights.

Files and override values are read with YAML 1.2's core schema (``parse_yaml``), not PyYAML's
YAML 1.1: ``1:00`` is the text "1:00", not 60; ``off``, ``yes`` and ``no`` are text, not
booleans; ``010`` is ten; and a key given twice in one mapping is an error, not the last one.
"""

import dataclasses
import math
import re
import typing
from pathlib import Path
from typing import Literal

import yaml

from mptjax.errors import UserError


class ConfigError(UserError, ValueError):
    """A config file or override that does not fit the schema; the message names the key."""


class _CoreLoader(yaml.SafeLoader):
    """PyYAML's safe loader with YAML 1.2 core-schema scalars and duplicate keys refused."""


_CoreLoader.yaml_implicit_resolvers = {}
for _tag, _pattern, _first in (
        ("null", r"^(?:~|null|Null|NULL|)$", list("~nN") + [""]),
        ("bool", r"^(?:true|True|TRUE|false|False|FALSE)$", list("tTfF")),
        ("int", r"^(?:[-+]?[0-9]+|0o[0-7]+|0x[0-9a-fA-F]+)$", list("-+0123456789")),
        ("float", r"^(?:[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?|[-+]?\.(?:inf|Inf|INF)"
                  r"|\.(?:nan|NaN|NAN))$", list("-+.0123456789"))):
    _CoreLoader.add_implicit_resolver(f"tag:yaml.org,2002:{_tag}", re.compile(_pattern), _first)


def _core_int(loader, node):
    text = loader.construct_scalar(node)
    base = {"0o": 8, "0x": 16}.get(text[:2], 10)
    return int(text[2:] if base != 10 else text, base)


def _core_float(loader, node):
    text = loader.construct_scalar(node).lower()
    return float(text.replace(".inf", "inf").replace(".nan", "nan"))


def _unique_mapping(loader, node):
    seen = {}
    for key_node, _ in node.value:
        key = loader.construct_object(key_node)
        if key in seen:
            raise ConfigError(f"line {key_node.start_mark.line + 1}: key {key!r} given twice "
                              f"(first on line {seen[key]})")
        seen[key] = key_node.start_mark.line + 1
    return loader.construct_mapping(node)


_CoreLoader.add_constructor("tag:yaml.org,2002:int", _core_int)
_CoreLoader.add_constructor("tag:yaml.org,2002:float", _core_float)
_CoreLoader.add_constructor("tag:yaml.org,2002:map", _unique_mapping)


def parse_yaml(text: str):
    """YAML text -> Python values, with YAML 1.2 core scalars and duplicate keys refused
    (``ConfigError``); yaml.YAMLError for what is not YAML at all."""
    return yaml.load(text, Loader=_CoreLoader)


def _check_value(value, annotation, where):
    origin = typing.get_origin(annotation)
    if origin is tuple:  # tuple[float, ...] (any length) or tuple[int, int] (that length)
        args = typing.get_args(annotation)
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{where}: expected a list, got {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            args = (args[0],) * len(value)
        if len(value) != len(args):
            raise ConfigError(f"{where}: expected {len(args)} values, got {len(value)}")
        return tuple(_check_value(v, a, f"{where}[{i}]") for i, (v, a) in enumerate(zip(value, args, strict=True)))
    if origin is Literal:
        if value not in typing.get_args(annotation):
            raise ConfigError(f"{where}: {value!r} is not one of {typing.get_args(annotation)}")
        return value
    if annotation is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where}: expected true/false, got {value!r}")
        return value
    if annotation is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where}: expected an integer, got {value!r}")
        return value
    if annotation is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or math.isnan(value):
            raise ConfigError(f"{where}: expected a number, got {value!r}")
        return float(value)
    if annotation is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where}: expected a string, got {value!r}")
        return value
    raise TypeError(f"unsupported annotation {annotation} at {where}")  # a bug, not user input


def from_dict(cls, data, where="config"):
    """Build dataclass ``cls`` from a nested dict; unknown keys and bad types are errors."""
    if not isinstance(data, dict):
        raise ConfigError(f"{where}: expected a mapping, got {type(data).__name__}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise ConfigError(f"{where}: unknown key(s) {', '.join(map(repr, unknown))}; "
                          f"valid keys: {', '.join(fields)}")
    kwargs = {}
    for name, value in data.items():
        hint, key = hints[name], f"{where}.{name}"
        if dataclasses.is_dataclass(hint):
            kwargs[name] = from_dict(hint, value, key)
        else:
            kwargs[name] = _check_value(value, hint, key)
    return cls(**kwargs)


def to_dict(cfg):
    """Nested plain dict of a config dataclass (for YAML/JSON); tuples become lists."""
    return dataclasses.asdict(cfg, dict_factory=lambda items: {k: list(v) if isinstance(v, tuple) else v
                                                               for k, v in items})


def _set_path(data, dotted, value):
    node = data
    keys = dotted.split(".")
    for key in keys[:-1]:
        if not isinstance(node.get(key), dict):
            raise ConfigError(f"--set {dotted}: {key!r} is not a config section")
        node = node[key]
    if keys[-1] not in node:
        raise ConfigError(f"--set {dotted}: unknown key {keys[-1]!r}")
    node[keys[-1]] = value


def load(schema, path=None, overrides=(), defaults=None):
    """Build dataclass ``schema`` from a YAML file (or its defaults when ``path`` is None),
    then apply ``key=value`` overrides (values parsed as YAML 1.2 core scalars, e.g.
    ``tracker.max_age=40``; ``parse_yaml``).

    ``defaults``: changes to the schema's defaults that the file and overrides start from.
    """
    data = to_dict(schema())
    if defaults:
        data = _merge(data, defaults, "built-in defaults")
    where = "config"
    if path is not None:
        path = Path(path)
        where = f"{path}: config"     # keys follow: "x.yaml: config.tracker.max_age"
        try:
            loaded = parse_yaml(path.read_text()) or {}
        except OSError as err:
            raise ConfigError(f"cannot read config {path}: {err.strerror}") from None
        except UnicodeDecodeError:
            raise ConfigError(f"{path}: not a text file (a YAML config is UTF-8 text)") from None
        except yaml.YAMLError as err:
            raise ConfigError(f"{path}: not valid YAML: {err}") from None
        except ConfigError as err:
            raise ConfigError(f"{path}: {err}") from None
        data = _merge(data, loaded, where)
    for item in overrides:
        key, sep, raw = item.partition("=")
        if not sep:
            raise ConfigError(f"--set {item!r}: expected key=value")
        _set_path(data, key.strip(), override_value(item, raw))
    return from_dict(schema, data, where)


def override_value(item: str, raw: str):
    """The value of an override ``item`` (``key=raw``), parsed as YAML 1.2 core; a ConfigError
    naming the item where it is not YAML."""
    try:
        return parse_yaml(raw)
    except (yaml.YAMLError, ConfigError) as err:
        raise ConfigError(f"--set {item!r}: not a YAML value: {str(err).splitlines()[0]}") from None


def _merge(base, extra, where):
    if not isinstance(extra, dict):
        raise ConfigError(f"{where}: expected a mapping at the top level")
    out = dict(base)
    for key, value in extra.items():
        if isinstance(value, dict) and isinstance(base.get(key), dict):
            out[key] = _merge(base[key], value, f"{where}.{key}")
        else:
            out[key] = value
    return out


def dump(cfg):
    """YAML text of a config."""
    return yaml.safe_dump(to_dict(cfg), sort_keys=False)
