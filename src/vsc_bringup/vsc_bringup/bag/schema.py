"""Message definitions and type hashes for bag schemas, read from installed interface files.

No rclpy here. A rosbag2 Jazzy MCAP file stores, for every message type, a schema record of
encoding ``ros2msg`` whose data is the *full* definition text: the type's own ``.msg`` file,
then every type it depends on, each after a separator line of 80 ``=`` and a line
``MSG: pkg/Type``. Dependencies are found by scanning field types at line starts, visited
depth-first, in sorted order at each level, each type once. rosbag2 builds the text the same
way from the ``.msg`` files in each package's share directory; readers (rosbags, Foxglove,
``mcap_ros2``) parse it back into types, so a bag can be decoded without the packages.

Each channel also carries the RIHS01 type hash of its type (``topic_type_hash``), read from
``share/<pkg>/msg/<Type>.json`` (``type_hashes[0]``), which the ROS build generates.

Share directories: through ``ament_index_python`` when ``AMENT_PREFIX_PATH`` is set, else (and
as a fallback) ``sys.prefix/share``, where the PyPI wheels of the message packages put them.
"""
from __future__ import annotations

import json
import os
import re
import sys
from functools import lru_cache
from pathlib import Path

__all__ = ['SchemaError', 'normalize_type', 'normalize_recorded_type', 'split_type', 'share_dir', 'message_definition',
           'type_hash', 'starts_with_stamp', 'SEPARATOR']

#: The separator line rosbag2 writes before each dependency's definition.
SEPARATOR = '=' * 80

_TYPE_RE = re.compile(r'^([A-Za-z0-9_]+)/(?:msg/)?([A-Za-z0-9_]+)$')
# Any interface a bag may record: messages, and the srv / action event and feedback types that
# rosbag2 records (service introspection: pkg/srv/Name_Event).
_ANY_TYPE_RE = re.compile(r'^[A-Za-z0-9_]+/(?:msg|srv|action)/[A-Za-z0-9_]+$')
# A field type at the start of a line, optionally an array, followed by whitespace.
_FIELD_RE = re.compile(r'(?:^|\n)\s*([A-Za-z0-9_/]+)(?:\[[^\]]*\])?\s+')
_PRIMITIVES = frozenset({'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16',
                         'uint16', 'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring'})


class SchemaError(LookupError):
    """A message type could not be found or understood."""


def normalize_recorded_type(type_name: str) -> str:
    """A recorded type name as a bag stores it: ``pkg/msg|srv|action/Name`` as is (a copied
    bag brings its definitions), ``pkg/Name`` as ``pkg/msg/Name``; SchemaError otherwise."""
    if _ANY_TYPE_RE.match(type_name):
        return type_name
    return normalize_type(type_name)


def split_type(type_name: str) -> tuple[str, str]:
    """``('pkg', 'Type')`` from ``'pkg/msg/Type'`` or ``'pkg/Type'``."""
    match = _TYPE_RE.match(type_name)
    if match is None:
        raise SchemaError(f'message type {type_name!r} is not of the form pkg/msg/Type')
    return match.group(1), match.group(2)


def normalize_type(type_name: str) -> str:
    """The ROS 2 full name ``'pkg/msg/Type'`` (what rosbag2 stores as the topic type)."""
    pkg, name = split_type(type_name)
    return f'{pkg}/msg/{name}'


@lru_cache(maxsize=None)
def share_dir(package: str) -> Path:
    """The share directory of an installed package."""
    if os.environ.get('AMENT_PREFIX_PATH'):
        try:
            from ament_index_python.packages import (PackageNotFoundError,
                                                     get_package_share_directory)
            try:
                return Path(get_package_share_directory(package))
            except PackageNotFoundError:
                pass
        except ImportError:
            pass
    candidate = Path(sys.prefix) / 'share' / package
    if candidate.is_dir():
        return candidate
    raise SchemaError(f'package {package!r} not found (AMENT_PREFIX_PATH or {sys.prefix}/share)')


def _interface_file(type_name: str, suffix: str) -> Path:
    pkg, name = split_type(type_name)
    path = share_dir(pkg) / 'msg' / f'{name}{suffix}'
    if not path.is_file():
        raise SchemaError(f'no {suffix} file for {type_name!r}: {path}')
    return path


@lru_cache(maxsize=None)
def _msg_text(type_name: str) -> str:
    return _interface_file(type_name, '.msg').read_text(encoding='utf-8')


def _dependencies(text: str, package: str) -> list[str]:
    """Complex field types in a .msg text, as ``pkg/Type``, sorted, each once."""
    deps: set[str] = set()
    for match in _FIELD_RE.finditer(text):
        field_type = match.group(1)
        if field_type in _PRIMITIVES:
            continue
        deps.add(field_type if '/' in field_type else f'{package}/{field_type}')
    return sorted(deps)


@lru_cache(maxsize=None)
def message_definition(type_name: str) -> str:
    """The full ``ros2msg`` definition text of a type, as rosbag2 Jazzy writes it."""
    seen: set[str] = set()

    def expand(name: str, depth: int) -> str:
        if depth > 50:
            raise SchemaError(f'definition of {type_name!r} nests too deeply')
        pkg, _ = split_type(name)
        text = _msg_text(name)
        out = [text]
        for dep in _dependencies(text, pkg):
            if dep in seen:
                continue
            seen.add(dep)
            out.append(f'\n{SEPARATOR}\nMSG: {dep}\n')
            out.append(expand(dep, depth + 1))
        return ''.join(out)

    return expand(type_name, 0)


@lru_cache(maxsize=None)
def type_hash(type_name: str) -> str:
    """The RIHS01 type hash of a type (``RIHS01_<64 hex>``), from its generated .json file."""
    full = normalize_type(type_name)
    data = json.loads(_interface_file(type_name, '.json').read_text(encoding='utf-8'))
    for entry in data.get('type_hashes', []):
        if entry.get('type_name') == full:
            return str(entry['hash_string'])
    raise SchemaError(f'no type hash for {full!r} in its .json file')


@lru_cache(maxsize=None)
def starts_with_stamp(type_name: str) -> bool:
    """True if a message of this type serializes a ``builtin_interfaces/Time`` first.

    That holds for a type whose first field is a ``builtin_interfaces/Time`` (e.g.
    ``rosgraph_msgs/Clock``) or, recursively, a non-array message that does (e.g. a
    ``std_msgs/Header``, so every stamped type). For such types the stamp sits right after
    the CDR encapsulation header (see :func:`.writer.header_stamp_ns`).
    """
    pkg, name = split_type(type_name)
    if (pkg, name) == ('builtin_interfaces', 'Time'):
        return True
    for line in _msg_text(type_name).splitlines():
        line = line.split('#', 1)[0].strip()
        if not line or '=' in line.replace('<=', ''):   # blank, comment or constant
            continue
        field_type = line.split()[0]
        if '[' in field_type or '<=' in field_type or field_type in _PRIMITIVES:
            return False
        if '/' not in field_type:
            field_type = f'{pkg}/{field_type}'
        return starts_with_stamp(field_type)
    return False
