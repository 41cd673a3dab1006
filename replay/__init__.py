"""Replay: braking events, the model alongside each recording, estimators, Rerun output, CLI."""
