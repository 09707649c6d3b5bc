# The compiler's types for slave.py (Cython, pure-Python mode: fmus/fmi/law_compiler.py): the blocks' get, set
# and doStep bookkeeping, compiled as it is.
