"""Built-in inputs shipped in the package as ``extrutool.assets`` (see README.md here)."""
