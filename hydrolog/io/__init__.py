"""The canonical Log and its readers and writers, one module per format.

``read_log(path, map=None)`` and ``write_log(log, path)`` pick the format from the suffix
(or, for folders, from what is inside).  Every reader wraps its library's errors into
:class:`hydrolog.errors.LogReadError` naming the file; every writer writes to a temporary
name and renames it at the end.
"""

from hydrolog.io.log import Log, LogMeta
from hydrolog.io.registry import read_log, write_log

__all__ = ["Log", "LogMeta", "read_log", "write_log"]
