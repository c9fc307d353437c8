"""pythonfmu slaves, one folder per FMU, and the FMI-generic base slave. Imported as
``rockiso.fmu_src``. Keep this file free of imports: it is bundled into every FMU."""
