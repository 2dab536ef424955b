"""Protocol-level fakes of carbot's hardware (DESIGN.md section 5)."""
