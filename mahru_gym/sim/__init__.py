"""MuJoCo side of the walking loop: measurements, the step-able walking session, metrics."""
