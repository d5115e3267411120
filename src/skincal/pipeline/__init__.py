"""One function per user job, wiring the stages together (the CLI calls only these)."""
