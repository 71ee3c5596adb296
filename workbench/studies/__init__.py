"""Study files, validation and the runner."""
