"""Message definitions as rosbag2 stores them, and where a message's stamp is.

The schema of a channel is rosbag2_cpp's ``LocalMessageDefinitionSource`` text: one schema per
type, named ``pkg/msg/Type``, encoding ``ros2msg``, data = the type's ``.msg`` text followed by
every nested type (recursively, deduplicated, sorted as rosbag2 does), each after a line of 80
``=`` and a line ``MSG: pkg/Type``.  Texts are read from ``<prefix>/share/<pkg>/msg/`` on
AMENT_PREFIX_PATH; no ROS import.
"""
from __future__ import annotations

import os
import re
import struct
import sys
from pathlib import Path
from typing import Optional

SCHEMA_ENCODING = 'ros2msg'
DELIMITER = '=' * 80 + '\n'
_TYPE_NAME = re.compile(r'^([a-zA-Z0-9_]+)/(?:msg/|srv/)?([a-zA-Z0-9_]+)$')
_MSG_FIELD_TYPE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')
_IDL_INCLUDE = re.compile(r'(?:^|\n)#include\s+(?:"|<)([a-zA-Z0-9_/]+)\.idl(?:"|>)')
_PRIMITIVES = frozenset(('bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16',
                         'uint16', 'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring'))


class DefinitionNotFound(LookupError):
    """No ``.msg`` (or ``.idl``) file for a type on AMENT_PREFIX_PATH."""


def package_share(package: str, prefixes: Optional[list[str]] = None) -> Path:
    """The share directory of ``package`` (ament index first, then ``<prefix>/share/<pkg>``)."""
    prefixes = prefixes if prefixes is not None else ament_prefixes()
    for prefix in prefixes:
        marker = Path(prefix, 'share', 'ament_index', 'resource_index', 'packages', package)
        if marker.exists() and Path(prefix, 'share', package).is_dir():
            return Path(prefix, 'share', package)
    for prefix in prefixes:
        if Path(prefix, 'share', package).is_dir():
            return Path(prefix, 'share', package)
    raise DefinitionNotFound(f'package {package!r} not found on AMENT_PREFIX_PATH')


def ament_prefixes() -> list[str]:
    """AMENT_PREFIX_PATH, with this interpreter's prefix (where the ROS wheels live) last."""
    prefixes = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    return prefixes + [sys.prefix] if sys.prefix not in prefixes else prefixes


def _dependencies(text: str, package: str, fmt: str) -> list[str]:
    if fmt == 'IDL':
        return sorted(set(_IDL_INCLUDE.findall(text)))
    deps = set()
    for name in _MSG_FIELD_TYPE.findall(text):
        if name in _PRIMITIVES:
            continue
        deps.add(name if '/' in name else f'{package}/{name}')
    return sorted(deps)  # std::set order, as rosbag2 emits them


class MessageDefinitions:
    """Full ``ros2msg`` schema texts, resolved from ``<prefix>/share/<pkg>/msg/``, cached."""

    def __init__(self, prefixes: Optional[list[str]] = None):
        self._prefixes = prefixes
        self._texts: dict[tuple[str, str], str] = {}
        self._full: dict[str, tuple[str, str]] = {}

    def _load(self, type_name: str, fmt: str) -> str:
        key = (type_name, fmt)
        if key not in self._texts:
            match = _TYPE_NAME.match(type_name)
            if not match:
                raise DefinitionNotFound(f'type name {type_name!r} not understood')
            package, name = match.groups()
            path = package_share(package, self._prefixes) / 'msg' / f'{name}.{fmt.lower()}'
            if not path.is_file():
                raise DefinitionNotFound(f'{path} does not exist')
            self._texts[key] = path.read_text()
        return self._texts[key]

    def _full_text(self, root: str, fmt: str) -> str:
        seen: set[str] = set()

        def append(type_name: str, depth: int) -> str:
            if depth <= 0:
                raise DefinitionNotFound(f'recursion too deep resolving {root}')
            text = self._load(type_name, fmt)
            package = _TYPE_NAME.match(type_name).group(1)
            for dep in _dependencies(text, package, fmt):
                if dep not in seen:
                    seen.add(dep)
                    text += f'\n{DELIMITER}{fmt}: {dep}\n' + append(dep, depth - 1)
            return text

        text = append(root, 50)
        return text if fmt == 'MSG' else f'{DELIMITER}IDL: {root}\n' + text

    def get(self, type_name: str) -> tuple[str, str]:
        """(schema encoding, schema text) for ``pkg/msg/Type``; IDL when no .msg exists."""
        if type_name not in self._full:
            try:
                self._full[type_name] = (SCHEMA_ENCODING, self._full_text(type_name, 'MSG'))
            except DefinitionNotFound:
                self._full[type_name] = ('ros2idl', self._full_text(type_name, 'IDL'))
        return self._full[type_name]



def stamp_kind(schema_text: str) -> str:
    """'header' or 'time' when the message's first field is a std_msgs/Header or a Time."""
    for line in schema_text.split(DELIMITER)[0].splitlines():
        words = line.split('#')[0].split()
        if len(words) >= 2 and '=' not in line.split('#')[0]:
            if words[0] in ('std_msgs/Header', 'Header'):
                return 'header'
            return 'time' if words[0] == 'builtin_interfaces/Time' else ''
    return ''


def cdr_stamp_ns(data: bytes) -> Optional[int]:
    """sec/nanosec at the start of a CDR payload (a Header's or a Time's first fields)."""
    if len(data) < 12:
        return None
    endian = '<' if data[1] & 1 else '>'
    sec, nanosec = struct.unpack_from(endian + 'iI', data, 4)
    return sec * 1_000_000_000 + nanosec if sec >= 0 else None
