// apps/: the difftop command line.
