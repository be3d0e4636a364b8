"""The description of a task: the scenario and its files, the communication graph, the formation, the
reference trajectory, the imperfect conditions, the consensus errors, and the task distributions and
splits (docs/scenarios.md). Imports the physics only."""
