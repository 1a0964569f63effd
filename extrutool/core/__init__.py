"""Foundation the pipeline steps share: errors, input limits, atomic file output, image files, cameras and
surface frames. Imports nothing of extrutool outside this package."""
