"""The renderer: the only package that touches OpenGL (moderngl)."""
