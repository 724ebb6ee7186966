"""Pictures: stick-figure strips, animations and plots (matplotlib, imported on use)."""
