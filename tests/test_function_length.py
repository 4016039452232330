"""No function in src/ is longer than 60 lines (scripts/longest_functions.py lists the longest)."""

import importlib.util
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LIMIT = 60


def test_no_function_in_src_is_longer_than_the_limit():
    spec = importlib.util.spec_from_file_location("longest_functions",
                                                  ROOT / "scripts" / "longest_functions.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    long = [f"{where} ({n} lines)" for n, where in mod.functions(ROOT / "src") if n > LIMIT]
    assert not long, "\n".join(long)
