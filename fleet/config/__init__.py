"""Scenario files: TOML read into the frozen parameters of `fleet.core.params`, and written back."""
