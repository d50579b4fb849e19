"""Ray-traced truth. The only subpackage that imports mitsuba / drjit."""
