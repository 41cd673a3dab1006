"""Analysis of one recording: braking events, the model run alongside each, the measured
oscillation's growth rate, and the de-stabilizing speed from the data and from the model."""
