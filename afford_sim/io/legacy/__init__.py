"""The authors' published multi-affordance descriptor format (it-method.md §6), read and written."""
