# The compiler's types for sensor_model.py (Cython, pure-Python mode: fmus/fmi/law_compiler.py): the block's step path,
# compiled as it is.
