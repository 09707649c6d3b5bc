# The compiler's types for reference_trajectory.py (Cython, pure-Python mode: fmus/fmi/law_compiler.py): the block's step path,
# compiled as it is.
