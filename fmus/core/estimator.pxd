# The compiler's types for estimator.py (Cython, pure-Python mode: fmus/fmi/law_compiler.py): compiled as it is.
