"""Gas-particle coupling: void fraction, drag closures, interpolation, source distribution."""
