"""Quality tooling: the fuzzer of every boundary (``auv-formation fuzz``; docs/reliability.md)."""
