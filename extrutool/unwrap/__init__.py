"""Unwrap: xatlas charts and packing for glTF documents; xatlas itself runs in a child process."""
