"""The march's step budget, shared by the material schema (``maxSteps``), the shader's loop
bound and the preview-time override."""

#: The budget when a material does not say. The paper uses 30; most rays stop in far fewer, but
#: rays that skim a wall crawl at the minimum step, and on the 4:1 non-square hard case 48 steps
#: left 21 false-positive pixels where 64 left none (tests/test_render.py).
DEFAULT_MAX_STEPS = 64
#: Compile-time bound of the march loop in the shader: no budget can exceed it.
MAX_STEPS_LIMIT = 256
