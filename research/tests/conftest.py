"""The research tools' tests, outside the default suite (the tools are not installed):
`python -m pytest research/tests`. They run under the suite's settings and fixtures."""

import importlib.util
from pathlib import Path

_spec = importlib.util.spec_from_file_location("_suite_conftest", Path(__file__).resolve().parents[2] / "tests" / "conftest.py")
_suite = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_suite)
globals().update({k: v for k, v in vars(_suite).items() if not k.startswith("__")})
