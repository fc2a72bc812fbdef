"""Keyword arguments -> the C++ config parser's ``--set key=value`` overrides.

Every config key is accepted by its short alias (``agents``, ``horizon``,
``box``, ...) or by its full dotted name with ``__`` for the dot
(``env__box``, ``depaint__horizon``). Defaults, ranges and error messages are
the TOML config's own (io::parse_config); a bad key or value raises
``depaint.ConfigError`` (a ``ValueError``) naming it.
"""
import json
import numbers

from . import _core

ConfigError = _core.ConfigError


def _value_text(name, value):
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, numbers.Integral):
        return str(int(value))
    if isinstance(value, numbers.Real):
        return repr(float(value))
    if isinstance(value, str):
        return json.dumps(value)  # a TOML basic string
    raise TypeError(f"{name}: expected a bool, int, float or str, got {type(value).__name__}")


def overrides(kwargs):
    """``{"agents": 5, "env__box": 2.0}`` -> ``["agents=5", "env.box=2.0"]``."""
    out = []
    for name, value in kwargs.items():
        out.append(f"{name.replace('__', '.')}={_value_text(name, value)}")
    return out


def resolve(config=None, **kwargs):
    """The resolved configuration as TOML text (every key): ``config`` is a TOML
    file (or None for the defaults), ``kwargs`` override it."""
    return _core.resolve_config(str(config) if config is not None else "", overrides(kwargs))


def config_reference():
    """Every config key: dicts with ``key``, ``alias``, ``type``, ``default``, ``meaning``."""
    return _core.config_reference()
