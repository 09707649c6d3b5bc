# The compiler's types for control_allocator.py (Cython, pure-Python mode: fmus/fmi/law_compiler.py): the block's step path,
# compiled as it is.
