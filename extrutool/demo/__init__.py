"""The built-in assets and the demo pipeline run on them (and the paper's figures)."""
