// tasks/: task classes and the registry.
