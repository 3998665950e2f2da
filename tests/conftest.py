import math
import os
import sys

sys.path.insert(0, os.path.dirname(__file__))
os.environ.setdefault("MPLBACKEND", "Agg")

# Property tests.  Profiles (HYPOTHESIS_PROFILE):
#   ci (default, `make test`): derandomized -- the same examples on every run and machine, CI
#       included -- and each test's max_examples scaled by EXAMPLE_SCALE (at least
#       MIN_EXAMPLES), so that the suite fits its time budget;
#   full (`make test-all`): derandomized, every test's own max_examples;
#   explore: fresh random examples, every test's own max_examples.
# No example database is carried between runs.
from hypothesis import settings  # noqa: E402

settings.register_profile("ci", derandomize=True, database=None, print_blob=True)
settings.register_profile("full", derandomize=True, database=None, print_blob=True)
settings.register_profile("explore", database=None)
PROFILE = os.environ.get("HYPOTHESIS_PROFILE", "ci")
settings.load_profile(PROFILE)

EXAMPLE_SCALE = 0.25 if PROFILE == "ci" else 1.0
MIN_EXAMPLES = 5


def scaled_examples(n: int, scale: float = EXAMPLE_SCALE) -> int:
    """The example count a test declaring ``max_examples=n`` runs under the current profile."""
    return n if scale >= 1.0 else max(min(n, MIN_EXAMPLES), math.ceil(n * scale))


def pytest_collection_modifyitems(items):
    """Scale each property test's declared ``max_examples`` (once per test function, however
    many parametrized items share it).  A test's ``@settings`` are read when it runs, from the
    attribute hypothesis keeps on the test function."""
    if EXAMPLE_SCALE >= 1.0:
        return
    done = set()
    for item in items:
        fn = getattr(item, "obj", None)
        own = getattr(fn, "_hypothesis_internal_use_settings", None)
        if own is None or not getattr(fn, "is_hypothesis_test", False) or id(fn) in done:
            continue
        done.add(id(fn))
        fn._hypothesis_internal_use_settings = settings(
            own, max_examples=scaled_examples(own.max_examples))
