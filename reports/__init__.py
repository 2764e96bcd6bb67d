"""HTML reports built from runs and metrics (generated output goes under out/)."""
