"""Write-then-rename for every log writer: nothing half-written under the final name."""

from __future__ import annotations

import os
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

from hydrolog.errors import LogWriteError


@contextmanager
def atomic_file(path, keep_suffix: bool = False) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; when the block ends cleanly, rename it over ``path``.

    On any failure the temporary file is removed and ``path`` is left as it was; an OSError
    becomes a :class:`LogWriteError` naming ``path``.  ``keep_suffix`` keeps the suffix on the
    temporary name (``.x.tmp.log``), for writers that choose the format from it (python-can).
    """
    path = Path(path)
    tmp = (path.with_name(f".{path.stem}.tmp{path.suffix}") if keep_suffix
           else path.with_name(f".{path.name}.tmp"))
    try:
        yield tmp
        os.replace(tmp, path)
    except OSError as err:
        raise LogWriteError(f"{path}: {err}") from err
    finally:
        tmp.unlink(missing_ok=True)
