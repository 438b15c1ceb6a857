"""Which of the inputs a user names are logs: files, folders (recursively) and glob patterns.

``hydrolog report``, ``hydrolog batch`` and the pipeline take the same inputs:
:func:`expand_inputs` turns them into log paths and says what it left out (metadata sidecars,
files no reader knows), so that a shell's ``dir/*`` works as well as ``dir``.
"""

from __future__ import annotations

import glob
import os
from pathlib import Path
from typing import Iterable, Sequence

from hydrolog.errors import LogReadError
from hydrolog.io.registry import read_suffixes


def _is_bag_folder(p: Path) -> bool:
    return p.is_dir() and (p / "metadata.yaml").is_file()


def _is_log(p: Path, suffixes) -> bool:
    name = p.name
    if name.startswith(".") or name.endswith(".meta.json") or name in ("summary.json", "summary.csv"):
        return False
    return _is_bag_folder(p) or (p.is_file() and p.suffix.lower() in suffixes)


def _folder_logs(root: Path, suffixes) -> list[Path]:
    """Log files under ``root`` (recursively); a ROS 2 bag folder counts as one log."""
    out = []
    for dirpath, dirnames, filenames in os.walk(root):
        d = Path(dirpath)
        keep = []
        for name in sorted(dirnames):
            if _is_bag_folder(d / name):
                out.append(d / name)
            elif not name.startswith("."):
                keep.append(name)
        dirnames[:] = keep
        out += [d / f for f in filenames if _is_log(d / f, suffixes)]
    return sorted(out)


def expand_inputs(inputs: Iterable[str | os.PathLike], suffixes: Sequence[str] | None = None,
                  skipped: list | None = None) -> list[Path]:
    """Files, folders (their log files, recursively, sorted) and glob patterns -> log paths.

    A file named explicitly with a log suffix is kept even when it is not a good log (so that
    it is reported, not dropped).  Files that are no log at all -- ``.meta.json`` sidecars, a
    suffix no reader knows (``remake.sh``), as a shell's ``dir/*`` names them -- are left out
    and appended to ``skipped`` as ``(path, reason)``.  Duplicates are dropped, first
    occurrence wins.

    Raises
    ------
    LogReadError
        An input that is neither a file, a folder nor a pattern matching something, or inputs
        that hold no log at all.
    """
    suffixes = tuple(s.lower() for s in (suffixes or read_suffixes()))
    out: list[Path] = []
    left: list[tuple[str, str]] = []
    for raw in inputs:
        p = Path(raw)
        if _is_bag_folder(p):
            found = [p]
        elif p.is_file():
            if p.name.endswith(".meta.json"):
                left.append((str(p), "metadata sidecar of a CSV log"))
                continue
            if p.suffix.lower() not in suffixes:
                left.append((str(p), f"not a log format ({p.suffix or 'no suffix'})"))
                continue
            found = [p]
        elif p.is_dir():
            found = _folder_logs(p, suffixes)
        elif glob.has_magic(str(raw)):
            found = sorted(Path(q) for q in glob.glob(str(raw), recursive=True) if _is_log(Path(q), suffixes))
        else:
            raise LogReadError(f"{raw}: no such file or folder")
        if not found:
            raise LogReadError(f"{raw}: no log files ({', '.join(suffixes)}) found there")
        out += found
    if not out:
        names = ", ".join(p for p, _ in left) or "nothing"
        raise LogReadError(f"no log files among the inputs ({names}); known suffixes: {', '.join(suffixes)}")
    if skipped is not None:
        skipped += left
    seen, uniq = set(), []
    for p in out:
        key = os.path.abspath(p)
        if key not in seen:
            seen.add(key)
            uniq.append(p)
    return uniq
