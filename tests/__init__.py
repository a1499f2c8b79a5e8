"""cbkit's tests: a package, so that shared modules are imported by name (``tests.helpers``)."""
