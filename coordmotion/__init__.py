"""coordmotion: the one import namespace of this project (planner, limits, cli)."""
