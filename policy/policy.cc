// policy/: DiffTOP.
