"""Task-space controllers (filled in by the control work)."""
