"""Shared test configuration."""

from hypothesis import settings

# Property tests are deterministic and bounded in CI: derandomized, no deadline (timings on
# shared machines are noisy); each test sets its own max_examples.
settings.register_profile("myochain", derandomize=True, deadline=None, print_blob=True)
settings.load_profile("myochain")
