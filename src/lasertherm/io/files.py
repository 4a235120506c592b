"""Safe file output and YAML input.

Output (:func:`atomic_write`, :class:`OutputSet`): every output is written to a temporary name in its own
folder (``.<name>.lasertherm-<pid>-<random>.tmp``), flushed, and renamed over the target only when the
whole run succeeded; a command that fails leaves the old file or nothing, never half a file. The rules for
the target (docs/bad-input.md, "Files"):

- an output that is one of the run's inputs (same inode; :func:`register_inputs`) is refused;
- a symbolic link is followed explicitly: the file it points to is replaced and the link stays (a dangling
  link is refused);
- a character device or FIFO (``/dev/null``, ``/dev/stdout``, a pipe) is written through, not replaced;
  a FIFO without a reader is refused instead of blocking; block devices and sockets are refused;
- an existing file keeps its mode (and owner, when we may set it); a read-only file or one with several
  hard links (which a rename would split) is refused unless the policy says ``force``;
- several outputs of one run (:class:`OutputSet`) are committed together, after all of them were written;
  a folder output carries a marker (:data:`OWNED_MARKER`) and is replaced whole; a non-empty folder without
  the marker is not ours and is refused;
- temporary files of a run that was killed (SIGKILL, power loss) carry its process id; the next run that
  writes the same output removes them.

YAML input (:func:`load_yaml`, :func:`safe_load_limited`): always safe-loaded (no object construction), with
limits on file size, nesting depth and the size of the document after alias expansion, so that a 1 KB alias
bomb or 100 000 nested brackets are refused in milliseconds instead of eating the machine.

The code is in three modules, re-exported here (``from lasertherm.io.files import ...`` is the import path
to use): :mod:`.output_targets` (the checks above: policy, inputs, special files, folders),
:mod:`.atomic_output` (staged writing, :class:`OutputSet`, leftovers of killed runs) and :mod:`.yaml_input`
(input files, limited YAML).
"""

from __future__ import annotations

from lasertherm.io.atomic_output import (
    OutputSet,
    atomic_write,
    clean_leftovers,
    write_bytes_atomic,
    write_staged,
    write_text_atomic,
)
from lasertherm.io.output_targets import (
    FOLDER_INPUT_SUFFIXES,
    OWNED_MARKER,
    POLICY,
    OutputPolicy,
    check_folder_is_not_input,
    check_output,
    check_output_folder,
    claim_folder,
    clear_inputs,
    describe_os_error,
    register_inputs,
    set_force,
)
from lasertherm.io.yaml_input import (
    YAML_MAX_BYTES,
    YAML_MAX_DEPTH,
    YAML_MAX_NODES,
    check_input_file,
    dump_yaml,
    load_yaml,
    safe_load_limited,
)

__all__ = [
    "FOLDER_INPUT_SUFFIXES",
    "OWNED_MARKER",
    "POLICY",
    "YAML_MAX_BYTES",
    "YAML_MAX_DEPTH",
    "YAML_MAX_NODES",
    "OutputPolicy",
    "OutputSet",
    "atomic_write",
    "check_folder_is_not_input",
    "check_input_file",
    "check_output",
    "check_output_folder",
    "claim_folder",
    "clean_leftovers",
    "clear_inputs",
    "describe_os_error",
    "dump_yaml",
    "load_yaml",
    "register_inputs",
    "safe_load_limited",
    "set_force",
    "write_bytes_atomic",
    "write_staged",
    "write_text_atomic",
]
