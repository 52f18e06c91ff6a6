import os

import matplotlib
import pytest
from hypothesis import settings

matplotlib.use("Agg")
os.environ.setdefault("MPLBACKEND", "Agg")

# Hypothesis profiles (issue 17). "ci" (the default, used by `make test`) is derandomized: every
# run draws the same examples, so a red CI run can be reproduced and a green one means the same
# thing twice. "fuzz" (`make fuzz`) draws fresh random examples, FUZZ_FACTOR times as many as
# each test's own max_examples; `make fuzz` prints the seed so a failure can be replayed.
settings.register_profile("ci", derandomize=True, database=None, deadline=None, print_blob=True)
settings.register_profile("fuzz", derandomize=False, database=None, deadline=None, print_blob=True)
PROFILE = os.environ.get("HYPOTHESIS_PROFILE", "ci")
settings.load_profile(PROFILE)
FUZZ_FACTOR = int(os.environ.get("FUZZ_FACTOR", "20"))


def pytest_collection_modifyitems(config, items):
    for item in items:
        test = getattr(item, "obj", None)
        if not getattr(test, "is_hypothesis_test", False):
            continue
        item.add_marker(pytest.mark.property)
        if PROFILE != "fuzz":
            continue
        # a test's @settings(max_examples=N) overrides any profile, so scale it here
        own = getattr(test, "_hypothesis_internal_use_settings", None)
        if own is None:
            raise RuntimeError(f"{item.nodeid}: cannot read its hypothesis settings to scale them for fuzzing")
        test._hypothesis_internal_use_settings = settings(own, max_examples=own.max_examples * FUZZ_FACTOR,
                                                          derandomize=False, database=None)
