"""Flight analysis and plots from tlogs, optionally against a Plan."""
