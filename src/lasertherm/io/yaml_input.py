"""Input files and YAML: :func:`check_input_file` (a regular file, not a FIFO or device that would block
or never end) and YAML always safe-loaded (no object construction) with limits on file size, nesting depth
and the size of the document after alias expansion (:func:`safe_load_limited`, :func:`load_yaml`), so that
a 1 KB alias bomb or 100 000 nested brackets are refused in milliseconds instead of eating the machine;
:func:`dump_yaml` for output. Re-exported by :mod:`lasertherm.io.files`.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path
from typing import Any

import yaml

from lasertherm.errors import InputError
from lasertherm.io.output_targets import describe_os_error

#: Limits of :func:`safe_load_limited` (a camera, target or metadata.yaml file is a few kB, < 100 nodes deep).
YAML_MAX_BYTES = 16 * 1024 * 1024
YAML_MAX_DEPTH = 64
YAML_MAX_NODES = 1_000_000


def check_input_file(path: str | os.PathLike[str], what: str = "file") -> Path:
    """``path`` as a :class:`Path` if it is a regular file (symlinks followed); else :class:`InputError`
    (missing, a folder, a FIFO or device that would block or never end, unreadable)."""
    p = Path(path)
    try:
        st = os.stat(p)
    except FileNotFoundError as err:
        raise InputError(f"{what} {str(p)!r} does not exist; check the path") from err
    except OSError as err:
        raise InputError(describe_os_error(err, f"cannot read {what}")) from err
    if stat.S_ISDIR(st.st_mode):
        raise InputError(f"{what} {str(p)!r} is a folder; give a file")
    if not stat.S_ISREG(st.st_mode):
        raise InputError(
            f"{what} {str(p)!r} is not a regular file (a FIFO, device or socket); give a file on disk"
        )
    if not os.access(p, os.R_OK):
        raise InputError(f"cannot read {what} {str(p)!r}: permission denied; check its permissions")
    return p


class _LimitedLoader(yaml.SafeLoader):
    """A SafeLoader that refuses deep nesting and documents that alias expansion would make huge."""

    def __init__(self, stream: Any) -> None:
        super().__init__(stream)
        self._depth = 0

    def compose_node(self, parent: Any, index: Any) -> Any:
        self._depth += 1
        try:
            if self._depth > YAML_MAX_DEPTH:
                raise _YamlLimitError(f"nested deeper than {YAML_MAX_DEPTH} levels")
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1


class _YamlLimitError(Exception):
    pass


def _expanded_size(node: Any, memo: dict[int, int]) -> int:
    """Number of nodes of ``node`` with every alias expanded (memoised: linear in the composed graph)."""
    key = id(node)
    if key in memo:
        return memo[key]
    memo[key] = 1  # a cycle (recursive alias) counts once here; its size is caught by the limit below
    total = 1
    if isinstance(node, yaml.SequenceNode):
        for child in node.value:
            total += _expanded_size(child, memo)
            if total > YAML_MAX_NODES:
                break
    elif isinstance(node, yaml.MappingNode):
        for k, v in node.value:
            total += _expanded_size(k, memo) + _expanded_size(v, memo)
            if total > YAML_MAX_NODES:
                break
    memo[key] = total
    return total


def safe_load_limited(text: str | bytes) -> Any:
    """``yaml.safe_load`` with limits: at most :data:`YAML_MAX_DEPTH` levels of nesting and
    :data:`YAML_MAX_NODES` nodes after alias expansion; raises ``yaml.YAMLError`` (or
    :class:`InputError` for the limits) instead of hanging or exhausting memory."""
    if len(text) > YAML_MAX_BYTES:
        raise InputError(f"YAML text of {len(text)} bytes is larger than {YAML_MAX_BYTES} bytes")
    loader = _LimitedLoader(text)
    try:
        try:
            node = loader.get_single_node()
        except _YamlLimitError as err:
            raise InputError(f"YAML is {err}; a camera, target or bag metadata file is much flatter") from err
        except RecursionError as err:
            raise InputError("YAML is nested too deeply") from err
        if node is None:
            return None
        size = _expanded_size(node, {})
        if size > YAML_MAX_NODES:
            raise InputError(
                f"YAML expands to more than {YAML_MAX_NODES} nodes (aliases repeating aliases: a 'billion "
                "laughs' bomb?); refusing to build it"
            )
        return loader.construct_document(node)
    finally:
        loader.dispose()


def load_yaml(path: str | os.PathLike[str], what: str = "YAML file") -> dict[str, Any]:
    """Safe-load a YAML mapping with limits (:func:`safe_load_limited`); raise :class:`InputError` with a
    one-line reason on any problem."""
    p = check_input_file(path, what)
    try:
        size = p.stat().st_size
        if size > YAML_MAX_BYTES:
            raise InputError(f"{what} {str(p)!r} is {size} bytes; a YAML {what} is a few kB: check the path")
        raw = p.read_bytes()
    except OSError as err:
        raise InputError(describe_os_error(err, f"cannot read {what}")) from err
    try:
        data = safe_load_limited(raw.decode("utf-8"))
    except (yaml.YAMLError, UnicodeDecodeError) as err:
        raise InputError(f"{what} {str(p)!r} is not valid YAML: {str(err).splitlines()[0]}") from err
    except InputError as err:
        raise InputError(f"{what} {str(p)!r}: {err}") from err
    if not isinstance(data, dict):
        raise InputError(f"{what} {str(p)!r} must contain a YAML mapping at the top level")
    return data


def dump_yaml(data: Any) -> str:
    """YAML text with keys in insertion order and flow-style short lists."""
    return str(yaml.safe_dump(data, sort_keys=False, default_flow_style=None, width=120))
