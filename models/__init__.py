"""Pure physics of rockiso (numpy/scipy only; no FMI). Imported as ``rockiso.models``.

Every module here uses relative imports only, so that the package can be bundled into an FMU
under a name unique to the build (see rockiso.build).
"""
