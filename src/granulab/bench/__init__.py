"""Performance benchmarks: granulab kernels side by side with reference codes (LIGGGHTS)."""
