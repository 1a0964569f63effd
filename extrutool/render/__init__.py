"""Render: the only package that touches OpenGL (moderngl). ``options`` and ``features`` are
GL-free, so the library and the CLI can name techniques, debug views and defaults without
loading GL; ``preview`` is the API, ``renderer`` draws, ``programs`` composes the shaders."""
