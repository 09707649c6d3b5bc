# The compiler's types for attitude_estimator.py (Cython, pure-Python mode: fmus/fmi/law_compiler.py): the block's step path,
# compiled as it is.
