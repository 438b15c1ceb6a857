"""The canonical Log and its readers and writers, one module per format.

``read_log(path, channel_map=None)`` and ``write_log(log, path, format=None)`` pick the format
from the suffix (or, for folders, from what is inside); see :mod:`hydrolog.io.registry` for the
formats and :mod:`hydrolog.io.channelmap` for maps.  Every reader wraps its library's errors into
:class:`hydrolog.errors.LogReadError` naming the file; every writer writes to a temporary
name and renames it at the end.
"""

from hydrolog.io.channelmap import ChannelMap, load_channel_map
from hydrolog.io.log import Log, LogMeta, MissingChannelsError
from hydrolog.io.registry import detect_format, read_log, write_log

__all__ = ["ChannelMap", "Log", "LogMeta", "MissingChannelsError", "detect_format", "load_channel_map",
           "read_log", "write_log"]
