"""Stage layer: options, files and figures of a design stage around the numerics of ``synth``.

The CLI commands and the recipe engine call these; the numerics below take and return objects.
"""
