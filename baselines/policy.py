"""The learned-policy runtime, re-exported under its earlier home: it lives in :mod:`agents.policy`
(acting needs neither torch nor SB3), and published snippets import it from here."""

from agents.policy import (  # noqa: F401
    ALGOS,
    CHECKPOINTS,
    LearnedPolicy,
    checkpoint_meta,
    checkpoint_path,
    load_policy,
    shipped_checkpoints,
)
