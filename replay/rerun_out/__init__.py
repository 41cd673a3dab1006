"""The analysis in the Rerun viewer: entity layout, blueprint, and where the stream goes."""
