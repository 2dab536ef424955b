"""Protocol-level fakes of carbot's hardware, for tests and dry runs (DESIGN.md section 5)."""
