"""Training and evaluation scripts (thin; the library never imports them)."""
