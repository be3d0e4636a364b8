"""Studies above the environment: the paper reproduction, the chattering sweep, the scenario gallery,
the robustness study, their figures and the shared reporting helpers (``auv-formation``).

This layer imports the environment, the reference policies and the RL baselines; none of them
imports it back, so the environment package stays free of any policy.
"""
