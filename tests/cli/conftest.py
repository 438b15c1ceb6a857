"""Shared by the CLI tests: tests/io/conftest.py's synthetic logs, loaded once by path.

Tests are not a package (``--import-mode=importlib``), so a test module cannot import another
test folder's conftest; this one loads it as the module ``hydrolog_tests_io_helpers`` before
the CLI tests are collected, and they ``import hydrolog_tests_io_helpers``.
"""

import importlib.util
import sys
from pathlib import Path

IO_HELPERS = "hydrolog_tests_io_helpers"

if IO_HELPERS not in sys.modules:
    _spec = importlib.util.spec_from_file_location(IO_HELPERS, Path(__file__).resolve().parent.parent / "io" / "conftest.py")
    _mod = importlib.util.module_from_spec(_spec)
    sys.modules[IO_HELPERS] = _mod
    _spec.loader.exec_module(_mod)
